"""The velocity arm's supervisor, the differential-IK controller and the fingers' position command,
each on its own with fixed inputs: what passes, when it holds (zero velocity), the limits kept."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from sct_drake.control.diff_ik import DiffIkLaw
from sct_drake.scene.drivers import JacoLcm
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.diff_ik import DiffIkController, FingerPositions
from sct_drake.systems.supervisor import SupervisorLimits
from sct_drake.systems.velocity_supervisor import VelocitySupervisor

PERIOD = 0.01
ACCELERATION = 2.0
CONTROL = make_control_plant(load_scenario("container_shelf_jaco2_velocity"))
N_ARM = len(CONTROL.arm_velocity_indices)


class Bench:
    def __init__(self, *, max_tcp_speed: float = 0.25):
        self.system = VelocitySupervisor(
            CONTROL, SupervisorLimits(stale_status_s=3 * PERIOD, max_tcp_speed=max_tcp_speed), period=PERIOD, max_joint_acceleration=ACCELERATION
        )
        self.plant = CONTROL.plant
        self.context = self.system.CreateDefaultContext()
        self.q0 = self.plant.GetPositions(self.plant.CreateDefaultContext())
        self.velocity(np.zeros(N_ARM))
        self.state(self.q0, np.zeros(len(self.q0)))
        self.system.GetInputPort("status_utime").FixValue(self.context, [math.nan])
        self.press(0.0, 0.0)
        self.simulator = Simulator(self.system, self.context)
        self.utime = 0
        self.periods = 0  # updates done: each run advances to the middle of the next period

    def velocity(self, v):
        self.system.GetInputPort("velocity").FixValue(self.context, np.asarray(v, dtype=float))

    def state(self, q, v):
        self.system.GetInputPort("robot_state").FixValue(self.context, np.concatenate([q, v]))

    def press(self, estop, reset):
        self.system.GetInputPort("estop").FixValue(self.context, [estop])
        self.system.GetInputPort("estop_reset").FixValue(self.context, [reset])

    def run(self, periods: int, *, fresh: bool = True):
        for _ in range(periods):
            if fresh:
                self.utime += int(PERIOD * 1e6)
                self.system.GetInputPort("status_utime").FixValue(self.context, [float(self.utime)])
            self.simulator.AdvanceTo((self.periods + 0.5) * PERIOD)
            self.periods += 1

    @property
    def summary(self) -> dict:
        return self.system.GetOutputPort("summary").Eval(self.context)

    @property
    def command(self) -> np.ndarray:
        return self.system.GetOutputPort("command").Eval(self.context)


def test_before_any_status_the_command_is_zero_velocity():
    bench = Bench()
    bench.velocity(np.full(N_ARM, 0.01))
    bench.run(3, fresh=False)
    assert bench.summary["holding"] == "no_status"
    np.testing.assert_array_equal(bench.command, 0.0)


def test_a_small_velocity_passes_once_the_acceleration_limit_lets_it():
    bench = Bench()
    v = np.full(N_ARM, 0.01)  # 0.01 rad/s: under a * h = 0.02 rad/s per period
    bench.velocity(v)
    bench.run(2)
    np.testing.assert_allclose(bench.command, v)
    assert bench.summary["clipped"] == 0


def test_a_step_in_velocity_is_ramped_at_the_acceleration_limit():
    bench = Bench(max_tcp_speed=10.0)
    v = np.zeros(N_ARM)
    v[0] = 0.3
    bench.velocity(v)
    commands = []
    for _ in range(20):
        bench.run(1)
        commands.append(bench.command.copy())
    steps = np.diff(np.array([np.zeros(N_ARM)] + commands), axis=0)
    assert np.all(np.abs(steps) <= ACCELERATION * PERIOD + 1e-12)
    np.testing.assert_allclose(commands[-1], v)  # it got there in 15 periods
    assert bench.summary["clipped"] > 0


def test_a_joint_faster_than_its_limit_is_scaled_with_the_others_into_it():
    bench = Bench(max_tcp_speed=10.0)
    limit = bench.system.max_speeds
    v = 3.0 * limit * np.linspace(-1.0, 1.0, N_ARM)
    bench.velocity(v)
    bench.run(200)
    assert np.max(np.abs(bench.command) / limit) == pytest.approx(1.0)
    np.testing.assert_allclose(bench.command / np.max(np.abs(bench.command)), v / np.max(np.abs(v)), atol=1e-9)  # the direction kept


def test_the_tcp_speed_of_a_command_is_kept_under_its_limit():
    bench = Bench(max_tcp_speed=0.05)
    bench.velocity(0.5 * bench.system.max_speeds)
    bench.run(100)
    context = bench.plant.CreateDefaultContext()
    bench.plant.SetPositions(context, bench.q0)
    J = bench.plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, CONTROL.end_effector_frame, np.zeros(3), bench.plant.world_frame(), bench.plant.world_frame()
    )[:, CONTROL.arm_velocity_indices]
    assert np.linalg.norm(J @ bench.command) == pytest.approx(0.05, rel=1e-6)


@pytest.mark.parametrize("fault", ["stale", "nonfinite", "out_of_range", "estop"])
def test_each_fault_ends_in_zero_velocity_within_three_status_periods(fault):
    bench = Bench()
    bench.velocity(np.full(N_ARM, 0.01))
    bench.run(3)
    assert np.any(bench.command != 0.0)
    if fault == "stale":
        bench.run(3 + 1, fresh=False)  # stale after 3 periods without a status, held at the next update
    else:
        if fault == "nonfinite":
            bench.state(np.full(len(bench.q0), np.nan), np.zeros(len(bench.q0)))
        elif fault == "out_of_range":
            bench.state(bench.plant.GetPositionUpperLimits() + 1.0, np.zeros(len(bench.q0)))
        else:
            bench.press(1.0, 0.0)
        bench.run(1)
    assert bench.summary["holding"] != "none"
    np.testing.assert_array_equal(bench.command, 0.0)
    assert bench.summary["holds"] == 1


def test_the_estop_latches_until_released_and_reset_then_the_command_ramps_up_again():
    bench = Bench()
    bench.velocity(np.full(N_ARM, 0.01))
    bench.run(2)
    bench.press(1.0, 0.0)
    bench.run(1)
    bench.press(0.0, 0.0)
    bench.run(3)
    assert bench.summary["holding"] == "estop"
    bench.press(0.0, 1.0)
    bench.run(1)
    bench.press(0.0, 0.0)
    bench.run(1)
    assert bench.summary["holding"] == "none" and bench.summary["estops"] == 1
    np.testing.assert_allclose(bench.command, 0.01)


@settings(max_examples=25, deadline=None)
@given(st.floats(-50.0, 50.0), st.integers(0, 1000))
def test_every_command_keeps_the_speed_and_acceleration_limits(scale, seed):
    bench = Bench()
    rng = np.random.default_rng(seed)
    previous = np.zeros(N_ARM)
    for _ in range(5):
        bench.velocity(scale * rng.standard_normal(N_ARM))
        bench.run(1)
        command = bench.command
        assert np.all(np.abs(command) <= bench.system.max_speeds + 1e-12)
        assert np.all(np.abs(command - previous) <= ACCELERATION * PERIOD + 1e-12)
        previous = command.copy()


def _controller():
    law = DiffIkLaw.for_driver(CONTROL, JacoLcm())
    system = DiffIkController(CONTROL, law)
    context = system.CreateDefaultContext()
    q = CONTROL.plant.GetDefaultPositions()
    system.GetInputPort("robot_state").FixValue(context, np.concatenate([q, np.zeros(len(q))]))
    system.GetInputPort("nullspace_posture").FixValue(context, q[CONTROL.arm_position_indices])
    plant_context = CONTROL.plant.CreateDefaultContext()
    X = CONTROL.end_effector_frame.CalcPoseInWorld(plant_context)
    return system, context, q, X


def test_the_diff_ik_controller_moves_the_tcp_toward_the_desired_pose():
    system, context, q, X = _controller()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, 0.05])
    system.GetInputPort("desired_pose").FixValue(context, AbstractValue.Make(X_goal))
    Simulator(system, context).AdvanceTo(0.1)
    v = system.GetOutputPort("arm_velocities").Eval(context)
    plant_context = CONTROL.plant.CreateDefaultContext()
    J = CONTROL.plant.CalcJacobianTranslationalVelocity(
        plant_context, JacobianWrtVariable.kV, CONTROL.end_effector_frame, np.zeros(3), CONTROL.plant.world_frame(), CONTROL.plant.world_frame()
    )[:, CONTROL.arm_velocity_indices]
    tcp = J @ v
    assert tcp[2] > 0.9 * np.linalg.norm(tcp) > 0.0  # upward
    assert system.GetOutputPort("faults").Eval(context) == {}  # no fault counted


@pytest.mark.parametrize("fault", ["state_nonfinite", "command_nonfinite"])
def test_the_diff_ik_controller_stops_on_a_non_finite_input_and_counts_it(fault):
    system, context, q, X = _controller()
    system.GetInputPort("desired_pose").FixValue(context, AbstractValue.Make(X))
    if fault == "state_nonfinite":
        system.GetInputPort("robot_state").FixValue(context, np.full(2 * len(q), np.nan))
    else:
        system.GetInputPort("nullspace_posture").FixValue(context, np.full(N_ARM, np.nan))
    Simulator(system, context).AdvanceTo(0.05)
    np.testing.assert_array_equal(system.GetOutputPort("arm_velocities").Eval(context), 0.0)
    assert system.GetOutputPort("faults").Eval(context)[fault] >= 1


def test_finger_positions_follow_the_hand_command_and_keep_the_last_valid_one():
    system = FingerPositions(CONTROL, period=PERIOD)
    context = system.CreateDefaultContext()
    robot = CONTROL.scenario.robot
    simulator = Simulator(system, context)
    for command, expected in ((0.0, robot.hand_open), (1.0, robot.hand_closed), (math.nan, robot.hand_closed), (3.0, robot.hand_closed)):
        system.get_input_port().FixValue(context, [command])
        simulator.AdvanceTo(context.get_time() + PERIOD)
        np.testing.assert_allclose(system.get_output_port().Eval(context), expected)
