"""SlerpInterpolator alone: the commanded pose is a fixed input value (changed between steps), the
periodic unrestricted update is driven by a Simulator on the system alone."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from sct_drake.geometry.interpolation import rotation_angle, step_toward
from sct_drake.systems.interpolator import DEFAULT_ANGULAR_ACCELERATION, DEFAULT_LINEAR_ACCELERATION, DEFAULT_PERIOD, SlerpInterpolator

PI = math.pi
#: Round-off allowance on per-step distances (m, rad).
EPS = 1e-12
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

rpy_strategy = st.tuples(st.floats(-PI, PI), st.floats(-PI / 2, PI / 2), st.floats(-PI, PI))
position_strategy = st.tuples(*(st.floats(-0.3, 0.3) for _ in range(3)))
pose_strategy = st.builds(lambda rpy, p: RigidTransform(RollPitchYaw(*rpy), list(p)), rpy_strategy, position_strategy)
#: A command sequence: (commanded pose, number of periods it is held).
commands_strategy = st.lists(st.tuples(pose_strategy, st.integers(1, 40)), min_size=1, max_size=6)


class Stepper:
    """The interpolator alone in a Simulator; ``step`` runs one periodic update."""

    def __init__(self, interpolator: SlerpInterpolator, X_start: RigidTransform = RigidTransform()):
        self.interpolator = interpolator
        self.context = interpolator.CreateDefaultContext()
        interpolator.set_pose(self.context, X_start)
        self.command(X_start)
        self.simulator = Simulator(interpolator, self.context)
        self.steps = 0

    def command(self, X: RigidTransform) -> None:
        self.interpolator.GetInputPort("commanded_pose").FixValue(self.context, X)

    def pose(self) -> RigidTransform:
        return RigidTransform(self.interpolator.GetOutputPort("pose").Eval(self.context))

    def speeds(self) -> np.ndarray:
        return self.interpolator.GetOutputPort("speeds").Eval(self.context).copy()

    def step(self) -> RigidTransform:
        self.steps += 1
        # Updates at 0, T, 2T, ...: advancing to (k - 1/2) T has run exactly k of them.
        self.simulator.AdvanceTo((self.steps - 0.5) * self.interpolator.period)
        return self.pose()


def _moved(X_a: RigidTransform, X_b: RigidTransform) -> tuple[float, float]:
    return float(np.linalg.norm(X_b.translation() - X_a.translation())), rotation_angle(X_a.rotation(), X_b.rotation())


def _run_to_target(stepper: Stepper, target: RigidTransform, max_steps: int = 3000):
    """Steps toward a fixed ``target`` until the pose stops changing; the per-step (linear,
    angular) speeds."""
    stepper.command(target)
    speeds = []
    X = stepper.pose()
    for _ in range(max_steps):
        X_next = stepper.step()
        linear, angular = _moved(X, X_next)
        if linear == 0.0 and angular == 0.0:
            break
        speeds.append((linear / stepper.interpolator.period, angular / stepper.interpolator.period))
        X = X_next
    else:
        raise AssertionError(f"the interpolator did not stop within {max_steps} steps")
    return np.array(speeds).reshape(-1, 2)


@SETTINGS
@given(start=pose_strategy, commands=commands_strategy)
def test_no_step_exceeds_the_speed_limits_or_accelerates_faster_than_the_ramps(start, commands):
    interpolator = SlerpInterpolator(initial_pose=start, max_linear_speed=0.1, max_angular_speed=0.5)
    stepper = Stepper(interpolator, start)
    period = interpolator.period
    X = stepper.pose()
    previous = np.zeros(2)
    for X_command, periods in commands:
        stepper.command(X_command)
        for _ in range(periods):
            X_next = stepper.step()
            linear, angular = _moved(X, X_next)
            assert linear <= 0.1 * period + EPS
            assert angular <= 0.5 * period + EPS
            speeds = np.array([linear, angular]) / period
            # Speeding up is bounded by the ramp accelerations (slowing down may be abrupt when
            # the command jumps next to the current pose).
            assert speeds[0] - previous[0] <= DEFAULT_LINEAR_ACCELERATION * period + 1e-9
            assert speeds[1] - previous[1] <= DEFAULT_ANGULAR_ACCELERATION * period + 1e-9
            # The speeds output reports the step just taken.
            np.testing.assert_allclose(stepper.speeds(), speeds, atol=1e-9)
            previous = speeds
            X = X_next


@SETTINGS
@given(start=pose_strategy, target=pose_strategy)
def test_it_reaches_a_fixed_target_exactly_and_stays_there(start, target):
    stepper = Stepper(SlerpInterpolator(initial_pose=start), start)
    _run_to_target(stepper, target)
    assert stepper.pose().IsExactlyEqualTo(target)
    for _ in range(5):
        assert stepper.step().IsExactlyEqualTo(target)
    np.testing.assert_array_equal(stepper.speeds(), [0.0, 0.0])


@pytest.mark.slow
@SETTINGS
@given(start=pose_strategy, target=pose_strategy)
def test_it_starts_and_stops_smoothly(start, target):
    linear_distance, angular_distance = _moved(start, target)
    assume(linear_distance > 1e-6 or angular_distance > 1e-6)
    stepper = Stepper(SlerpInterpolator(initial_pose=start), start)
    speeds = _run_to_target(stepper, target)
    period = DEFAULT_PERIOD
    a_linear, a_angular = DEFAULT_LINEAR_ACCELERATION, DEFAULT_ANGULAR_ACCELERATION
    # Start: from rest, the first step is at most one period of acceleration.
    assert speeds[0, 0] <= a_linear * period + 1e-12
    assert speeds[0, 1] <= a_angular * period + 1e-12
    # Stop: once the speed has peaked it never increases again (trapezoid, no second hump) ...
    for column in (0, 1):
        peak = int(np.argmax(speeds[:, column]))
        assert np.all(np.diff(speeds[peak:, column]) <= 1e-9), f"speed {column} rises after its peak"
    # ... and the last step is slow: v <= sqrt(2 a d) with d <= v T gives v <= 2 a T (or the
    # floor the interpolator keeps for the last millimetres).
    assert speeds[-1, 0] <= max(2.0 * a_linear * period, 1e-3) + 1e-9
    assert speeds[-1, 1] <= max(2.0 * a_angular * period, 1e-2) + 1e-9
    if linear_distance > 0.02 or angular_distance > 0.2:
        # A long move has a ramp down: the last steps are slower than the peak.
        peak = speeds.max(axis=0)
        dominant = 0 if linear_distance / 0.1 >= angular_distance / 0.5 else 1
        assert speeds[-1, dominant] < 0.5 * peak[dominant]


def test_a_straight_move_follows_the_trapezoid_profile():
    start = RigidTransform()
    target = RigidTransform([0.2, 0.0, 0.0])
    interpolator = SlerpInterpolator(initial_pose=start)
    speeds = _run_to_target(Stepper(interpolator, start), target)[:, 0]
    a, T = DEFAULT_LINEAR_ACCELERATION, DEFAULT_PERIOD
    # Ramp up by a T per period to the maximum speed, cruise, ramp down.
    np.testing.assert_allclose(speeds[:5], a * T * np.arange(1, 6), rtol=1e-9)
    assert np.isclose(speeds.max(), interpolator.max_linear_speed)
    cruise = np.flatnonzero(np.isclose(speeds, interpolator.max_linear_speed))
    assert cruise[0] == round(interpolator.max_linear_speed / (a * T)) - 1
    np.testing.assert_allclose(np.sum(speeds) * T, 0.2, rtol=1e-9)
    # Total time: about d / v_max + v_max / a (the trapezoid), within a few periods.
    assert abs(len(speeds) * T - (0.2 / 0.1 + 0.1 / a)) < 5 * T


def test_set_pose_restarts_at_rest_at_the_given_pose():
    interpolator = SlerpInterpolator()
    stepper = Stepper(interpolator)
    stepper.command(RigidTransform([1.0, 0.0, 0.0]))
    for _ in range(30):
        stepper.step()
    assert stepper.speeds()[0] > 0.05
    X_new = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.0, 0.5, 0.0])
    interpolator.set_pose(stepper.context, X_new)
    assert stepper.pose().IsExactlyEqualTo(X_new)
    np.testing.assert_array_equal(stepper.speeds(), [0.0, 0.0])
    stepper.command(RigidTransform(X_new.rotation(), [1.0, 0.5, 0.0]))
    X_next = stepper.step()
    assert _moved(X_new, X_next)[0] <= DEFAULT_LINEAR_ACCELERATION * DEFAULT_PERIOD + 1e-12


def test_a_reversed_command_reverses_the_motion_with_bounded_acceleration():
    period, a = DEFAULT_PERIOD, DEFAULT_LINEAR_ACCELERATION
    stepper = Stepper(SlerpInterpolator())
    stepper.command(RigidTransform([1.0, 0.0, 0.0]))
    for _ in range(40):  # cruising at the maximum speed
        stepper.step()
    previous = stepper.pose()
    velocity = np.array([stepper.speeds()[0], 0.0, 0.0])
    stepper.command(RigidTransform([-1.0, 0.0, 0.0]))
    for _ in range(5):
        X = stepper.step()
        new_velocity = (X.translation() - previous.translation()) / period
        assert np.linalg.norm(new_velocity - velocity) <= a * period + 1e-9
        previous, velocity = X, new_velocity


@settings(max_examples=60, deadline=None)
@given(start=pose_strategy, target=pose_strategy, linear=st.floats(1e-4, 0.2), angular=st.floats(1e-3, 1.0))
def test_a_step_is_step_toward_and_reports_how_far_it_moved(start, target, linear, angular):
    X_next, moved_linear, moved_angular = SlerpInterpolator.step(start, target, linear, angular)
    expected = step_toward(start, target, max_linear_step=linear, max_angular_step=angular)
    np.testing.assert_array_equal(X_next.GetAsMatrix4(), expected.GetAsMatrix4())
    assert moved_linear == pytest.approx(np.linalg.norm(expected.translation() - start.translation()), rel=1e-9, abs=1e-12)
    assert moved_angular == pytest.approx(rotation_angle(start.rotation(), expected.rotation()), rel=1e-7, abs=1e-7)


unit = (
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: v / np.linalg.norm(v))
)


@settings(max_examples=25, deadline=None)
@given(direction=unit, back=unit, distance=st.floats(0.05, 0.5), cruise=st.integers(3, 40))
def test_a_command_behind_the_moving_pose_is_reached_after_a_brake_of_bounded_acceleration(direction, back, distance, cruise):
    period, a = DEFAULT_PERIOD, DEFAULT_LINEAR_ACCELERATION
    stepper = Stepper(SlerpInterpolator())
    stepper.command(RigidTransform(2.0 * direction))
    for _ in range(cruise):
        stepper.step()
    previous = stepper.pose()
    velocity = stepper.speeds()[0] * direction
    # Anywhere behind the pose (against its velocity), also at an angle.
    back = back - max(float(back @ direction), 0.0) * direction - 0.1 * direction
    assume(np.linalg.norm(back) > 1e-3)
    target = RigidTransform(previous.translation() + distance * back / np.linalg.norm(back))
    stepper.command(target)
    braking = True
    for _ in range(600):
        X = stepper.step()
        new_velocity = (X.translation() - previous.translation()) / period
        if braking:  # along the old velocity, one period's change of speed at a time
            assert np.linalg.norm(new_velocity - velocity) <= a * period + 1e-9
            braking = float(np.linalg.norm(new_velocity)) > 0.0 and float(new_velocity @ direction) > 0.0
        previous, velocity = X, new_velocity
    assert not braking
    np.testing.assert_allclose(stepper.pose().translation(), target.translation(), atol=1e-9)


def test_a_reversed_rotation_brakes_with_bounded_angular_acceleration():
    period, alpha = DEFAULT_PERIOD, DEFAULT_ANGULAR_ACCELERATION
    stepper = Stepper(SlerpInterpolator())
    stepper.command(RigidTransform(RollPitchYaw(0.0, 0.0, 2.5), [0.0, 0.0, 0.0]))
    for _ in range(30):
        stepper.step()
    previous, speed = stepper.pose(), stepper.speeds()[1]
    assert speed > 10 * alpha * period
    stepper.command(RigidTransform(RollPitchYaw(0.0, 0.0, -0.5), [0.0, 0.0, 0.0]))
    yaw = RollPitchYaw(previous.rotation()).yaw_angle()
    rate = speed
    for _ in range(int(speed / (alpha * period)) + 10):  # the brake, then the ramp the other way
        X = stepper.step()
        new_yaw = RollPitchYaw(X.rotation()).yaw_angle()
        new_rate = (new_yaw - yaw) / period
        assert abs(new_rate - rate) <= alpha * period + 1e-7
        yaw, rate = new_yaw, new_rate
    assert rate < 0.0
    for _ in range(400):
        stepper.step()
    assert RollPitchYaw(stepper.pose().rotation()).yaw_angle() == pytest.approx(-0.5, abs=1e-9)
