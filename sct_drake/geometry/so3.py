"""Rotations: the one SO(3) module (log, angle, Rodrigues, roll-pitch-yaw, angle wrapping).

Every rotation error of the package comes from here (the interpolator, the TSR's ``closest``, the
guidance constraint, the planner's IK, the impedance controller's :func:`rotation_vector`). Scalar
functions take 3x3 arrays (or Drake ``RotationMatrix`` / ``RigidTransform`` where noted); the
batched ones take (k, 3, 3) stacks. The accuracy notes: docs/design-notes.md.
Pure numpy + ``pydrake.math``; the lowest layer of the package.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

__all__ = [
    "TWO_PI",
    "as_rotation_matrix",
    "relative_axis_angle",
    "rotation_angle",
    "rotation_angles",
    "rotation_vector",
    "axis_angle_rotations",
    "rpy_matrices",
    "shift_angle_towards_interval",
    "wrap_angles_into_bounds",
]

TWO_PI = 2.0 * math.pi
_ANGLE_EPSILON = 1e-15


def as_rotation_matrix(rotation) -> np.ndarray:
    """3x3 numpy matrix from a RotationMatrix, a RigidTransform (its rotation) or a 3x3 array."""
    if isinstance(rotation, RotationMatrix):
        return rotation.matrix()
    if isinstance(rotation, RigidTransform):
        return rotation.rotation().matrix()
    matrix = np.asarray(rotation, dtype=float)
    if matrix.shape != (3, 3):
        raise ValueError(f"expected a RotationMatrix or a 3x3 array, got shape {matrix.shape}")
    return matrix


def relative_axis_angle(R_a: np.ndarray, R_b: np.ndarray) -> tuple[float, np.ndarray]:
    """Axis-angle ``(theta, axis)`` of ``R_a^T R_b`` with ``theta`` in ``[0, pi]`` (shortest arc).

    The log of SO(3) in the body frame of ``R_a``. Near pi the axis is taken from the symmetric
    part, its sign from the skew part.
    """
    R_ab = R_a.T @ R_b
    skew_vector = 0.5 * np.array([R_ab[2, 1] - R_ab[1, 2], R_ab[0, 2] - R_ab[2, 0], R_ab[1, 0] - R_ab[0, 1]])
    sin_theta = float(np.linalg.norm(skew_vector))
    cos_theta = min(max(0.5 * (R_ab[0, 0] + R_ab[1, 1] + R_ab[2, 2] - 1.0), -1.0), 1.0)  # the trace, on three floats
    theta = math.atan2(sin_theta, cos_theta)
    if theta < _ANGLE_EPSILON:
        return 0.0, np.array([1.0, 0.0, 0.0])
    if cos_theta > -0.9:
        return theta, skew_vector / sin_theta
    # Near pi: R = cos I + sin [a]x + (1 - cos) a a^T, so a a^T = (sym(R) - cos I) / (1 - cos).
    outer = (0.5 * (R_ab + R_ab.T) - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    column = int(np.argmax(np.diag(outer)))
    axis = outer[:, column] / math.sqrt(max(outer[column, column], 1e-300))
    axis /= np.linalg.norm(axis)
    if float(axis @ skew_vector) < 0.0:
        axis = -axis
    return theta, axis


def rotation_angle(R_a, R_b) -> float:
    """Angle in ``[0, pi]`` of the relative rotation ``R_a^T R_b`` (the geodesic distance on SO(3)).

    Accepts RotationMatrix, RigidTransform (its rotation is used) or 3x3 arrays.
    """
    R_ab = as_rotation_matrix(R_a).T @ as_rotation_matrix(R_b)
    sin_theta = 0.5 * math.sqrt((R_ab[2, 1] - R_ab[1, 2]) ** 2 + (R_ab[0, 2] - R_ab[2, 0]) ** 2 + (R_ab[1, 0] - R_ab[0, 1]) ** 2)
    cos_theta = min(1.0, max(-1.0, 0.5 * (R_ab[0, 0] + R_ab[1, 1] + R_ab[2, 2] - 1.0)))
    return math.atan2(sin_theta, cos_theta)


def rotation_angles(M: np.ndarray) -> np.ndarray:
    """The rotation angle in ``[0, pi]`` of each matrix of a (k, 3, 3) stack (batched, atan2)."""
    sin_angle = 0.5 * np.sqrt((M[:, 2, 1] - M[:, 1, 2]) ** 2 + (M[:, 0, 2] - M[:, 2, 0]) ** 2 + (M[:, 1, 0] - M[:, 0, 1]) ** 2)
    cos_angle = 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1.0)
    return np.arctan2(sin_angle, cos_angle)


def rotation_vector(R_target, R_current) -> np.ndarray:
    """The world-frame rotation vector w (axis * angle) with exp(w) R_current = R_target.

    The log of SO(3) in the world frame: the orientation error of the planner's IK, of the
    impedance controller and of the bench's baseline. Accepts 3x3 arrays or RotationMatrix.
    """
    R_target, R_current = as_rotation_matrix(R_target), as_rotation_matrix(R_current)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = (R_target @ R_current.T).ravel().tolist()
    x, y, z = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    cos_angle = min(max(0.5 * (r00 + r11 + r22 - 1.0), -1.0), 1.0)
    angle = math.acos(cos_angle)
    if angle < 1e-9:
        return np.array([x, y, z])
    if math.pi - angle < 1e-6:  # near pi: the axis from the diagonal, signs from the skew part
        axis = [math.sqrt(max((d + 1.0) / 2.0, 0.0)) for d in (r00, r11, r22)]
        signs = [1.0 if v >= 0 else -1.0 for v in (x, y, z)]
        return np.array([a * sgn * angle for a, sgn in zip(axis, signs)])
    scale = angle / math.sin(angle)
    return np.array([x * scale, y * scale, z * scale])


def rotation_vector_into(out: np.ndarray, R_target: np.ndarray, R_current: np.ndarray) -> None:
    """``out[:3] = rotation_vector(R_target, R_current)`` for 3x3 arrays, by the same operations
    in the same order (no conversions, no new array; near pi it asks :func:`rotation_vector`): for
    the loops that run it every step (the IK, the impedance law)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = (R_target @ R_current.T).ravel().tolist()
    x, y, z = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    angle = math.acos(min(max(0.5 * (r00 + r11 + r22 - 1.0), -1.0), 1.0))
    if angle < 1e-9:
        out[0], out[1], out[2] = x, y, z
    elif math.pi - angle < 1e-6:
        out[:3] = rotation_vector(R_target, R_current)
    else:
        scale = angle / math.sin(angle)
        out[0], out[1], out[2] = x * scale, y * scale, z * scale


def axis_angle_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) about one unit ``axis`` by each of ``angles`` (Rodrigues: the exp)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    angles = np.asarray(angles, dtype=float)
    return np.eye(3)[None] + np.sin(angles)[:, None, None] * K + (1.0 - np.cos(angles))[:, None, None] * (K @ K)


def rpy_matrices(angles: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (Drake's RollPitchYaw) for each row ``[roll, pitch, yaw]`` of a (k, 3) array."""
    cr, cp, cy = np.cos(angles).T
    sr, sp, sy = np.sin(angles).T
    R = np.empty((angles.shape[0], 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def shift_angle_towards_interval(value: float, lower: float, upper: float, *, slack: float) -> tuple[float, float]:
    """``value + 2 pi k`` inside ``[lower, upper]`` (smallest ``|k|``) if any, else the nearest one.

    Returns ``(shifted_value, distance_to_interval)``; the distance is 0 inside (with ``slack``).
    """
    k_min = math.ceil((lower - slack - value) / TWO_PI)
    k_max = math.floor((upper + slack - value) / TWO_PI)
    if k_min <= k_max:
        k = 0 if k_min <= 0 <= k_max else (k_min if k_min > 0 else k_max)
        return value + TWO_PI * k, 0.0
    # No shift lands inside: value + 2 pi k_max is below the interval, value + 2 pi k_min above it.
    below = value + TWO_PI * k_max
    above = value + TWO_PI * k_min
    distance_below = lower - below
    distance_above = above - upper
    if distance_below < distance_above or (distance_below == distance_above and abs(k_max) <= abs(k_min)):
        return below, distance_below
    return above, distance_above


def wrap_angles_into_bounds(angles: np.ndarray, lower: np.ndarray, upper: np.ndarray, *, slack: float) -> np.ndarray:
    """The roll-pitch-yaw representation of the rotation ``RollPitchYaw(angles)`` nearest the bounds.

    A rotation has two roll-pitch-yaw triples, ``(r, p, y)`` and ``(r + pi, pi - p, y + pi)``, and each
    angle may be shifted by multiples of ``2 pi``. Among all of these, pick the one that lies inside the
    bounds if any does (preferring the given triple and the smallest shifts), otherwise the one whose
    summed distance (over roll, pitch, yaw) to the bound intervals is smallest. ``lower`` and
    ``upper`` are the 3 angle bounds; ``slack`` the round-off an angle may stick out by. (At gimbal
    lock, pitch = +-pi/2, there is a continuum of triples; only the two above are considered.)
    """
    roll, pitch, yaw = (float(a) for a in angles)
    representations = ((roll, pitch, yaw), (roll + math.pi, math.pi - pitch, yaw + math.pi))
    best_angles = None
    best_distance = math.inf
    for representation in representations:
        shifted = []
        total_distance = 0.0
        for value, low, high in zip(representation, lower, upper):
            shifted_value, distance = shift_angle_towards_interval(value, float(low), float(high), slack=slack)
            shifted.append(shifted_value)
            total_distance += distance
        if total_distance < best_distance - slack:
            best_angles, best_distance = shifted, total_distance
    return np.array(best_angles)
