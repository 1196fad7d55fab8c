"""The one spherical linear interpolator of end-effector poses (paper sec. III, sec. V-A).

Both the planner's connect step (:func:`interpolate_path`) and the runtime interpolator LeafSystem
(:func:`step_toward`, once per time step) call it, so the planned and the executed paths from the
same start towards the same target are the same poses. :func:`slerp_pose` interpolates position
linearly and orientation by slerp on the shortest arc, both at a constant rate.
The paper's reasons and the path's properties: docs/design-notes.md.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.geometry.so3 import axis_angle_rotations, relative_axis_angle, rotation_angle, rotation_vector
from sct_drake.geometry.speeds import SpeedLimits

__all__ = [
    "DEFAULT_MAX_LINEAR_SPEED",
    "DEFAULT_MAX_ANGULAR_SPEED",
    "DEFAULT_TIME_STEP",
    "axis_angle_rotations",
    "rotation_angle",
    "rotation_vector",
    "slerp_pose",
    "step_toward",
    "interpolate_path",
    "interpolate_path_arrays",
    "path_fractions",
]


#: Default speed limits of the interpolator (m/s, rad/s): :class:`SpeedLimits`,
#: which a scenario's ``control.speeds`` overrides.
DEFAULT_MAX_LINEAR_SPEED = SpeedLimits().max_linear_speed
DEFAULT_MAX_ANGULAR_SPEED = SpeedLimits().max_angular_speed

#: Default period of the interpolator, in s (100 Hz, the rate of the runtime interpolator LeafSystem and
#: the spacing of the planner's connect paths).
DEFAULT_TIME_STEP = 0.01


def _check_pose(X, name: str) -> None:
    if not isinstance(X, RigidTransform):
        raise ValueError(f"{name} must be a RigidTransform, got {type(X).__name__}")


def slerp_pose(X_a: RigidTransform, X_b: RigidTransform, s: float) -> RigidTransform:
    """The pose at fraction ``s`` in ``[0, 1]`` of the way from ``X_a`` to ``X_b``.

    Position is interpolated linearly; rotation by slerp on the shortest arc (see the module
    docstring). ``s == 0`` returns ``X_a`` and ``s == 1`` returns ``X_b`` exactly (as copies).
    """
    _check_pose(X_a, "X_a")
    _check_pose(X_b, "X_b")
    s = float(s)
    if not (0.0 <= s <= 1.0):
        raise ValueError(f"interpolation fraction s must lie in [0, 1], got {s}")
    if s == 0.0:
        return RigidTransform(X_a)
    if s == 1.0:
        return RigidTransform(X_b)
    p_a = X_a.translation()
    p_b = X_b.translation()
    position = (1.0 - s) * p_a + s * p_b
    R_a = X_a.rotation().matrix()
    theta, axis = relative_axis_angle(R_a, X_b.rotation().matrix())
    if theta == 0.0:
        rotation = RotationMatrix(X_a.rotation())
    else:
        rotation = X_a.rotation() @ RotationMatrix(AngleAxis(s * theta, axis))
    return RigidTransform(rotation, position)


def step_toward(X_current: RigidTransform, X_target: RigidTransform, *, max_linear_step: float, max_angular_step: float) -> RigidTransform:
    """One velocity-limited interpolator step from ``X_current`` towards ``X_target``.

    Moves along :func:`slerp_pose` ``(X_current, X_target, s)`` by the largest fraction ``s`` for which
    the translation is at most ``max_linear_step`` (m) *and* the rotation is at most
    ``max_angular_step`` (rad); both parts move by the same fraction, so the pose stays on the slerp
    path. If the target is already within both limits, returns the target exactly (a copy).
    """
    _check_pose(X_current, "X_current")
    _check_pose(X_target, "X_target")
    for name, value in (("max_linear_step", max_linear_step), ("max_angular_step", max_angular_step)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value}")
    linear_distance = float(np.linalg.norm(X_target.translation() - X_current.translation()))
    angular_distance = rotation_angle(X_current.rotation(), X_target.rotation())
    if linear_distance <= max_linear_step and angular_distance <= max_angular_step:
        return RigidTransform(X_target)
    fraction = 1.0
    if linear_distance > max_linear_step:
        fraction = min(fraction, max_linear_step / linear_distance)
    if angular_distance > max_angular_step:
        fraction = min(fraction, max_angular_step / angular_distance)
    return slerp_pose(X_current, X_target, fraction)


def path_fractions(X_a: RigidTransform, X_b: RigidTransform, *, max_linear_step: float, max_angular_step: float) -> np.ndarray:
    """The slerp fractions ``s`` of the poses that repeated :func:`step_toward` visits.

    Every step moves the same fraction ``c = min(max_linear_step / d_linear, max_angular_step /
    d_angular)`` of the whole geodesic (both remainders shrink in proportion, so the same limit
    binds throughout), until the remainder is within both limits and the next step lands on the
    target: ``s = c, 2c, ..., m c, 1`` with ``m = ceil(1/c) - 1``.
    """
    linear_distance = float(np.linalg.norm(X_b.translation() - X_a.translation()))
    angular_distance = rotation_angle(X_a.rotation(), X_b.rotation())
    fractions = []
    if linear_distance > max_linear_step:
        fractions.append(max_linear_step / linear_distance)
    if angular_distance > max_angular_step:
        fractions.append(max_angular_step / angular_distance)
    if not fractions:
        return np.ones(1)
    c = min(fractions)
    m = max(math.ceil(1.0 / c - 1e-9) - 1, 0)
    return np.append(np.arange(1, m + 1) * c, 1.0)


def interpolate_path_arrays(
    X_a: RigidTransform,
    X_b: RigidTransform,
    *,
    max_linear_speed: float = DEFAULT_MAX_LINEAR_SPEED,
    max_angular_speed: float = DEFAULT_MAX_ANGULAR_SPEED,
    time_step: float = DEFAULT_TIME_STEP,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`interpolate_path` as numpy arrays: positions (n, 3) and rotation matrices (n, 3, 3).

    Computed in closed form (:func:`path_fractions` on the geodesic of :func:`slerp_pose`), all
    waypoints at once; the last is ``X_b`` exactly.
    """
    _check_pose(X_a, "X_a")
    _check_pose(X_b, "X_b")
    for name, value in (("max_linear_speed", max_linear_speed), ("max_angular_speed", max_angular_speed), ("time_step", time_step)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value}")
    s = path_fractions(X_a, X_b, max_linear_step=max_linear_speed * time_step, max_angular_step=max_angular_speed * time_step)
    p_a, p_b = X_a.translation(), X_b.translation()
    positions = p_a[None, :] + s[:, None] * (p_b - p_a)[None, :]
    R_a, R_b = X_a.rotation().matrix(), X_b.rotation().matrix()
    theta, axis = relative_axis_angle(R_a, R_b)
    rotations = R_a[None] @ axis_angle_rotations(axis, s * theta)
    positions[-1] = p_b
    rotations[-1] = R_b
    return positions, rotations


def interpolate_path(
    X_a: RigidTransform,
    X_b: RigidTransform,
    *,
    max_linear_speed: float = DEFAULT_MAX_LINEAR_SPEED,
    max_angular_speed: float = DEFAULT_MAX_ANGULAR_SPEED,
    time_step: float = DEFAULT_TIME_STEP,
) -> list[RigidTransform]:
    """The poses the runtime interpolator visits going from ``X_a`` to a fixed target ``X_b``.

    These are the poses of repeated :func:`step_toward` with ``max_linear_step = max_linear_speed *
    time_step`` and ``max_angular_step = max_angular_speed * time_step``, starting at ``X_a`` and
    stopping when the target is reached, computed in closed form (:func:`path_fractions`). ``X_a`` is
    not included; ``X_b`` is the last element (so the path from a pose to itself is ``[X_b]``). Used
    by the planner's connect step (paper sec. V-A, "Connecting and checking"), so the checked paths
    are the ones the robot will follow.
    """
    positions, rotations = interpolate_path_arrays(
        X_a, X_b, max_linear_speed=max_linear_speed, max_angular_speed=max_angular_speed, time_step=time_step
    )
    path = [RigidTransform(RotationMatrix(R), p) for R, p in zip(rotations[:-1], positions[:-1])]
    path.append(RigidTransform(X_b))
    return path
