"""Properties of sct_drake.geometry.interpolation: the one slerp interpolator (paper sec. III, V-A)."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from strategies import PI, SETTINGS, poses

from sct_drake.geometry.interpolation import (
    DEFAULT_MAX_ANGULAR_SPEED,
    DEFAULT_MAX_LINEAR_SPEED,
    DEFAULT_TIME_STEP,
    interpolate_path,
    rotation_angle,
    slerp_pose,
    step_toward,
)
from sct_drake.geometry.so3 import relative_axis_angle

pose_strategy = poses(0.5)


step_strategy = st.floats(1e-3, 0.2)


def translation_distance(X_a, X_b):
    return float(np.linalg.norm(X_a.translation() - X_b.translation()))


def rotation_distance(X_a, X_b):
    return rotation_angle(X_a.rotation(), X_b.rotation())


# ---------------------------------------------------------------------------------- rotation_angle


@SETTINGS
@given(axis=st.tuples(*(st.floats(-1, 1) for _ in range(3))), angle=st.floats(0.0, PI))
def test_rotation_angle_is_the_angle_of_the_relative_rotation(axis, angle):
    axis = np.array(axis)
    assume(np.linalg.norm(axis) > 1e-3)
    R_a = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.0))
    R_b = R_a @ RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis)))
    assert rotation_angle(R_a, R_b) == pytest.approx(angle, abs=1e-9)
    assert rotation_angle(R_b, R_a) == pytest.approx(angle, abs=1e-9)


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy)
def test_the_relative_axis_angle_is_the_one_of_the_trace_and_the_skew_part(X_a, X_b):
    R_a, R_b = X_a.rotation().matrix(), X_b.rotation().matrix()
    R_ab = R_a.T @ R_b
    skew = 0.5 * np.array([R_ab[2, 1] - R_ab[1, 2], R_ab[0, 2] - R_ab[2, 0], R_ab[1, 0] - R_ab[0, 1]])
    expected = math.atan2(float(np.linalg.norm(skew)), float(np.clip(0.5 * (np.trace(R_ab) - 1.0), -1.0, 1.0)))
    theta, axis = relative_axis_angle(R_a, R_b)
    assert theta == (expected if expected >= 1e-15 else 0.0)  # the same operations: bit for bit
    np.testing.assert_allclose(R_a @ AngleAxis(theta, axis).rotation(), R_b, atol=1e-9)


def test_rotation_angle_is_accurate_near_zero_and_near_pi():
    R = RotationMatrix()
    assert rotation_angle(R, RotationMatrix.MakeZRotation(1e-10)) == pytest.approx(1e-10, rel=1e-6)
    assert rotation_angle(R, RotationMatrix.MakeXRotation(PI - 1e-9)) == pytest.approx(PI - 1e-9, abs=1e-12)


# ---------------------------------------------------------------------------------- slerp_pose


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy)
def test_slerp_endpoints_are_exactly_the_given_poses(X_a, X_b):
    assert slerp_pose(X_a, X_b, 0.0).IsExactlyEqualTo(X_a)
    assert slerp_pose(X_a, X_b, 1.0).IsExactlyEqualTo(X_b)


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy, s=st.floats(0.0, 1.0))
def test_slerp_moves_position_linearly_and_rotation_at_a_constant_rate(X_a, X_b, s):
    total_angle = rotation_distance(X_a, X_b)
    assume(total_angle < PI - 1e-6)  # at exactly pi the shortest arc is not unique
    X_s = slerp_pose(X_a, X_b, s)
    np.testing.assert_allclose(X_s.translation(), (1 - s) * X_a.translation() + s * X_b.translation(), atol=1e-12)
    assert rotation_distance(X_a, X_s) == pytest.approx(s * total_angle, abs=1e-9)
    assert rotation_distance(X_s, X_b) == pytest.approx((1 - s) * total_angle, abs=1e-9)


def test_slerp_takes_the_shortest_arc_when_the_quaternions_have_opposite_signs():
    # Yaw +2 and yaw -2: quaternions (cos 1, 0, 0, sin 1) and (cos 1, 0, 0, -sin 1) have a negative dot
    # product, so the short way (2 pi - 4 = 2.28 rad) goes through yaw pi, the long way through 0.
    X_a = RigidTransform(RollPitchYaw(0, 0, 2.0), [0, 0, 0])
    X_b = RigidTransform(RollPitchYaw(0, 0, -2.0), [0, 0, 0])
    q_a, q_b = X_a.rotation().ToQuaternion(), X_b.rotation().ToQuaternion()
    assert np.dot(q_a.wxyz(), q_b.wxyz()) < 0
    middle = slerp_pose(X_a, X_b, 0.5)
    assert abs(RollPitchYaw(middle.rotation()).yaw_angle()) == pytest.approx(PI, abs=1e-9)
    assert rotation_distance(X_a, middle) == pytest.approx(PI - 2.0, abs=1e-9)


def test_slerp_is_the_same_for_q_and_minus_q():
    q = Quaternion(np.array([0.3, -0.5, 0.7, 0.4]) / np.linalg.norm([0.3, -0.5, 0.7, 0.4]))
    minus_q = Quaternion(-q.wxyz())
    X_a = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0, 0, 0])
    X_b = RigidTransform(RotationMatrix(q), [1, 0, 0])
    X_b_minus = RigidTransform(RotationMatrix(minus_q), [1, 0, 0])
    for s in (0.25, 0.5, 0.75):
        assert slerp_pose(X_a, X_b, s).IsNearlyEqualTo(slerp_pose(X_a, X_b_minus, s), 1e-12)


def test_slerp_rejects_a_fraction_outside_zero_one():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        slerp_pose(RigidTransform(), RigidTransform(), 1.5)


# ---------------------------------------------------------------------------------- step_toward


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy, max_linear_step=step_strategy, max_angular_step=step_strategy)
def test_step_toward_never_exceeds_either_limit(X_a, X_b, max_linear_step, max_angular_step):
    X_next = step_toward(X_a, X_b, max_linear_step=max_linear_step, max_angular_step=max_angular_step)
    assert translation_distance(X_a, X_next) <= max_linear_step * (1 + 1e-12)
    assert rotation_distance(X_a, X_next) <= max_angular_step * (1 + 1e-9) + 1e-12


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy, max_linear_step=step_strategy, max_angular_step=step_strategy)
def test_step_toward_moves_by_the_largest_fraction_allowed(X_a, X_b, max_linear_step, max_angular_step):
    X_next = step_toward(X_a, X_b, max_linear_step=max_linear_step, max_angular_step=max_angular_step)
    linear, angular = translation_distance(X_a, X_b), rotation_distance(X_a, X_b)
    assume(angular < PI - 1e-6)
    if linear <= max_linear_step and angular <= max_angular_step:
        assert X_next.IsExactlyEqualTo(X_b)
    else:
        fraction = min(max_linear_step / linear if linear > 0 else 1.0, max_angular_step / angular if angular > 0 else 1.0)
        assert X_next.IsNearlyEqualTo(slerp_pose(X_a, X_b, fraction), 1e-9)
        # One of the two limits is saturated.
        saturated_linear = math.isclose(translation_distance(X_a, X_next), max_linear_step, rel_tol=1e-9)
        saturated_angular = math.isclose(rotation_distance(X_a, X_next), max_angular_step, rel_tol=1e-6)
        assert saturated_linear or saturated_angular


def test_step_toward_returns_the_target_exactly_when_within_the_limits():
    X_a = RigidTransform(RollPitchYaw(0.0, 0.0, 0.1), [0.0, 0.0, 0.0])
    X_b = RigidTransform(RollPitchYaw(0.0, 0.0, 0.15), [0.001, 0.0, 0.0])
    X_next = step_toward(X_a, X_b, max_linear_step=0.001, max_angular_step=0.05 + 1e-12)
    assert X_next.IsExactlyEqualTo(X_b)


def test_step_toward_is_limited_by_the_tighter_of_the_two_limits():
    X_a = RigidTransform()
    X_b = RigidTransform(RollPitchYaw(0.0, 0.0, 1.0), [1.0, 0.0, 0.0])
    # linear limit allows 10 %, angular 5 %: the angular one binds.
    X_next = step_toward(X_a, X_b, max_linear_step=0.1, max_angular_step=0.05)
    np.testing.assert_allclose(X_next.translation(), [0.05, 0.0, 0.0], atol=1e-12)
    assert rotation_distance(X_a, X_next) == pytest.approx(0.05, abs=1e-12)


@pytest.mark.parametrize("limit", [0.0, -0.1, float("nan"), float("inf")])
def test_step_toward_rejects_limits_that_are_not_positive_and_finite(limit):
    with pytest.raises(ValueError, match="max_linear_step"):
        step_toward(RigidTransform(), RigidTransform([1, 0, 0]), max_linear_step=limit, max_angular_step=0.1)


# ---------------------------------------------------------------------------------- interpolate_path


@SETTINGS
@given(
    X_a=pose_strategy,
    X_b=pose_strategy,
    max_linear_speed=st.floats(0.05, 1.0),
    max_angular_speed=st.floats(0.2, 2.0),
    time_step=st.floats(0.01, 0.05),
)
def test_interpolate_path_reaches_the_target_within_the_speed_limits(X_a, X_b, max_linear_speed, max_angular_speed, time_step):
    path = interpolate_path(X_a, X_b, max_linear_speed=max_linear_speed, max_angular_speed=max_angular_speed, time_step=time_step)
    assert path[-1].IsExactlyEqualTo(X_b)
    previous = X_a
    for X in path:
        assert translation_distance(previous, X) <= max_linear_speed * time_step * (1 + 1e-9)
        assert rotation_distance(previous, X) <= max_angular_speed * time_step * (1 + 1e-6) + 1e-12
        previous = X
    needed = max(translation_distance(X_a, X_b) / (max_linear_speed * time_step), rotation_distance(X_a, X_b) / (max_angular_speed * time_step))
    assert math.ceil(needed - 1e-9) <= len(path) <= math.ceil(needed) + 1


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy)
def test_interpolate_path_stays_on_the_slerp_between_its_end_points(X_a, X_b):
    # The planner's connect step and the runtime interpolator produce the same path (sec. V-A).
    assume(rotation_distance(X_a, X_b) < PI - 1e-3)
    path = interpolate_path(X_a, X_b, max_linear_speed=0.5, max_angular_speed=2.0, time_step=0.02)
    linear, angular = translation_distance(X_a, X_b), rotation_distance(X_a, X_b)
    fraction_per_step = min(0.01 / linear if linear > 0 else math.inf, 0.04 / angular if angular > 0 else math.inf)
    for index, X in enumerate(path):
        s = min(1.0, (index + 1) * fraction_per_step)
        assert X.IsNearlyEqualTo(slerp_pose(X_a, X_b, s), 1e-7)


def test_interpolate_path_with_the_defaults_has_the_expected_number_of_steps():
    X_a = RigidTransform()
    X_b = RigidTransform([0.05, 0.0, 0.0])  # 0.05 m at 0.1 m/s and 0.01 s per step: 50 steps
    path = interpolate_path(X_a, X_b)
    assert DEFAULT_MAX_LINEAR_SPEED * DEFAULT_TIME_STEP == pytest.approx(0.001)
    assert DEFAULT_MAX_ANGULAR_SPEED > 0
    assert 50 <= len(path) <= 51
    assert path[-1].IsExactlyEqualTo(X_b)


def test_interpolate_path_from_a_pose_to_itself_is_just_that_pose():
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.1, 0.2, 0.3])
    path = interpolate_path(X, X)
    assert len(path) == 1 and path[0].IsExactlyEqualTo(X)


def _random_pose(rng):
    from pydrake.math import RollPitchYaw

    return RigidTransform(RollPitchYaw(*rng.uniform(-3, 3, 3)), rng.uniform(-1, 1, 3))


@pytest.mark.slow
@given(st.integers(min_value=0, max_value=10_000))
@settings(max_examples=60, deadline=None)
def test_closed_form_path_is_the_repeated_step_toward_path(seed):
    # The planner's path (closed form) and the runtime interpolator's (one step_toward per period)
    # visit the same poses.
    rng = np.random.default_rng(seed)
    X_a, X_b = _random_pose(rng), _random_pose(rng)
    path = interpolate_path(X_a, X_b, max_linear_speed=0.1, max_angular_speed=0.5, time_step=0.1)
    X, stepped = X_a, []
    while not X.IsExactlyEqualTo(X_b):
        X = step_toward(X, X_b, max_linear_step=0.01, max_angular_step=0.05)
        stepped.append(X)
    assert len(stepped) == len(path)
    for a, b in zip(stepped, path):
        np.testing.assert_allclose(a.GetAsMatrix4(), b.GetAsMatrix4(), atol=1e-12)
