"""The slerp interpolator LeafSystem (paper sec. III, [27])."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.control.faults import COMMAND_NONFINITE, counts_dict, pose_is_finite
from sct_drake.geometry.interpolation import DEFAULT_MAX_ANGULAR_SPEED, DEFAULT_MAX_LINEAR_SPEED, rotation_angle, slerp_pose
from sct_drake.geometry.so3 import rotation_vector

#: Accelerations of the speed ramps (m/s^2, rad/s^2): the interpolator starts and stops smoothly.
DEFAULT_LINEAR_ACCELERATION = 0.4
DEFAULT_ANGULAR_ACCELERATION = 2.0
DEFAULT_PERIOD = 0.01
#: A speed (m/s, rad/s) below which the pose counts as at rest for the reversal's brake (rounding of a
#: step that does not move that part).
_MOVING = 1e-9


class SlerpInterpolator(LeafSystem):
    """Tracks the commanded EE pose by spherical linear interpolation with velocity limits.

    Every ``period`` the pose moves as ``sct_drake.geometry.interpolation.step_toward`` moves it (along
    ``slerp_pose``, the same slerp the planner's connect step uses; :meth:`step` is that step
    with the two distances computed once) by at most ``linear_speed * period`` and
    ``angular_speed * period``, where the two speeds ramp up and down with bounded acceleration
    (a trapezoidal profile: ``v <= sqrt(2 a d)`` near the target) and never exceed
    ``max_linear_speed`` / ``max_angular_speed``. A command behind the moving pose (its direction
    against the last step's linear or angular velocity, while that part moves at all: above
    rounding, ``_MOVING``) does not reverse the motion at once: the pose brakes along its velocity with the same
    accelerations until it is at rest, then heads for the command (it goes on by at most
    ``v^2 / 2a``, 12.5 mm at the default limits). State: the interpolated pose (abstract), the two
    current speeds and the last step's velocity (linear and angular, world frame; discrete). A
    commanded pose with a non-finite entry is no command: the pose is held (at rest) for that
    period, and the sample counted (``faults``).

    .. pydrake_system::

        name: SlerpInterpolator
        input_ports:
        - commanded_pose
        output_ports:
        - pose
        - speeds
        - faults
    """

    def __init__(
        self,
        *,
        initial_pose: RigidTransform = RigidTransform(),
        max_linear_speed: float = DEFAULT_MAX_LINEAR_SPEED,
        max_angular_speed: float = DEFAULT_MAX_ANGULAR_SPEED,
        linear_acceleration: float = DEFAULT_LINEAR_ACCELERATION,
        angular_acceleration: float = DEFAULT_ANGULAR_ACCELERATION,
        period: float = DEFAULT_PERIOD,
    ):
        super().__init__()
        self.max_linear_speed = max_linear_speed
        self.max_angular_speed = max_angular_speed
        self.linear_acceleration = linear_acceleration
        self.angular_acceleration = angular_acceleration
        self.period = period
        self._command_port = self.DeclareAbstractInputPort("commanded_pose", AbstractValue.Make(RigidTransform()))
        self._pose_index = self.DeclareAbstractState(AbstractValue.Make(RigidTransform(initial_pose)))
        self._speed_index = self.DeclareDiscreteState(2)  # linear, angular
        self._velocity_index = self.DeclareDiscreteState(6)  # the last step's linear and angular velocity (world)
        # Outputs straight from the state (Drake copies it: no Python call per step).
        self.DeclareStateOutputPort("pose", self._pose_index)
        self.DeclareStateOutputPort("speeds", self._speed_index)
        self._fault_index = self.DeclareDiscreteState(1)  # command_nonfinite
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc={self.discrete_state_ticket(self._fault_index)}
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def set_pose(self, context: Context, X: RigidTransform) -> None:
        """Starts (or restarts) the interpolation at ``X``, at rest."""
        context.get_mutable_abstract_state(self._pose_index).set_value(RigidTransform(X))
        context.get_mutable_discrete_state(self._speed_index).SetFromVector(np.zeros(2))
        context.get_mutable_discrete_state(self._velocity_index).SetFromVector(np.zeros(6))

    def _calc_faults(self, context: Context, output) -> None:
        output.set_value(counts_dict(context.get_discrete_state(self._fault_index).get_value(), (COMMAND_NONFINITE,)))

    def next_speeds(self, X: RigidTransform, target: RigidTransform, speeds: np.ndarray) -> tuple[float, float]:
        """The speed limits of the next step: ramps with bounded acceleration, capped by the
        stopping distance and by the maximum speeds."""
        return self._next_speeds(*_distances(X, target), speeds)

    def _next_speeds(self, linear_distance: float, angular_distance: float, speeds: np.ndarray) -> tuple[float, float]:
        linear = min(
            self.max_linear_speed, speeds[0] + self.linear_acceleration * self.period, math.sqrt(2.0 * self.linear_acceleration * linear_distance)
        )
        angular = min(
            self.max_angular_speed, speeds[1] + self.angular_acceleration * self.period, math.sqrt(2.0 * self.angular_acceleration * angular_distance)
        )
        return linear, angular

    @staticmethod
    def step(
        X: RigidTransform, target: RigidTransform, max_linear_step: float, max_angular_step: float, distances: tuple[float, float] | None = None
    ) -> tuple[RigidTransform, float, float]:
        """``step_toward(X, target, ...)`` and how far it moved (m, rad): the largest slerp fraction
        within both steps, or the target itself when it is within both. ``distances``: the
        (linear, angular) distance from ``X`` to ``target`` if known."""
        linear_distance, angular_distance = distances if distances is not None else _distances(X, target)
        if linear_distance <= max_linear_step and angular_distance <= max_angular_step:
            return RigidTransform(target), linear_distance, angular_distance
        fraction = 1.0
        if linear_distance > max_linear_step:
            fraction = min(fraction, max_linear_step / linear_distance)
        if angular_distance > max_angular_step:
            fraction = min(fraction, max_angular_step / angular_distance)
        return slerp_pose(X, target, fraction), fraction * linear_distance, fraction * angular_distance

    def _update(self, context: Context, state) -> None:
        X = context.get_abstract_state(self._pose_index).get_value()
        target = self._command_port.Eval(context)
        if not pose_is_finite(target):
            count = context.get_discrete_state(self._fault_index).get_value()[0]
            state.get_mutable_discrete_state(self._fault_index).SetFromVector([count + 1])
            state.get_mutable_discrete_state(self._speed_index).SetFromVector(np.zeros(2))
            state.get_mutable_discrete_state(self._velocity_index).SetFromVector(np.zeros(6))
            return
        speeds = context.get_discrete_state(self._speed_index).get_value()
        velocity = context.get_discrete_state(self._velocity_index).get_value()
        braked = self.brake(X, target, speeds, velocity)
        if braked is None:
            distances = _distances(X, target)
            linear, angular = self._next_speeds(*distances, speeds)
            # A floor keeps the last millimetres from taking forever; it stays far below the limits.
            X_next, moved_linear, moved_angular = self.step(X, target, max(linear, 1e-3) * self.period, max(angular, 1e-2) * self.period, distances)
            new_speeds = [moved_linear / self.period, moved_angular / self.period]
        else:
            X_next, new_speeds = braked
        state.get_mutable_abstract_state(self._pose_index).set_value(X_next)
        state.get_mutable_discrete_state(self._speed_index).SetFromVector(new_speeds)
        state.get_mutable_discrete_state(self._velocity_index).SetFromVector(
            np.concatenate(
                [
                    (X_next.translation() - X.translation()) / self.period,
                    rotation_vector(X_next.rotation().matrix(), X.rotation().matrix()) / self.period,
                ]
            )
        )

    def brake(self, X: RigidTransform, target: RigidTransform, speeds: np.ndarray, velocity: np.ndarray):
        """``(the next pose, its two speeds)`` while a reversal brakes (see the class docstring), or
        None: no reversal. ``speeds`` (linear, angular) and ``velocity`` (the last step's, linear then
        angular, world frame) as in the state."""
        linear_step, angular_step = self.linear_acceleration * self.period, self.angular_acceleration * self.period
        linear_velocity, angular_velocity = velocity[:3], velocity[3:]
        reversing = speeds[0] > _MOVING and float((target.translation() - X.translation()) @ linear_velocity) < 0.0
        if not reversing and speeds[1] > _MOVING:
            reversing = float(rotation_vector(target.rotation().matrix(), X.rotation().matrix()) @ angular_velocity) < 0.0
        if not reversing:
            return None
        linear, angular = max(speeds[0] - linear_step, 0.0), max(speeds[1] - angular_step, 0.0)
        p = X.translation() + linear_velocity * (linear * self.period / max(speeds[0], 1e-300))
        R = X.rotation()
        if angular > 0.0:
            axis = angular_velocity / max(float(np.linalg.norm(angular_velocity)), 1e-300)
            R = RotationMatrix(AngleAxis(angular * self.period, axis)) @ R
        return RigidTransform(R, p), [linear, angular]


def _distances(X: RigidTransform, target: RigidTransform) -> tuple[float, float]:
    """(linear m, angular rad) distance between two poses."""
    return float(np.linalg.norm(target.translation() - X.translation())), rotation_angle(X.rotation(), target.rotation())
