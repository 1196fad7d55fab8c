"""The supervisor between the controller and an arm's driver, on its own with fixed inputs: what it
passes, when it holds and with what, the e-stop latch, the limits it keeps."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.supervisor import Supervisor, SupervisorLimits

PERIOD = 0.004
STALE_S = 0.008
CONTROL = make_control_plant(load_scenario("mug_table"))


class Bench:
    """A supervisor with fixed inputs, advanced period by period; the status is fresh whenever
    :meth:`status` is called with a new utime."""

    def __init__(self, *, adds_gravity: bool = False, max_tcp_speed: float = 0.25):
        self.system = Supervisor(
            CONTROL,
            SupervisorLimits(stale_status_s=STALE_S, max_tcp_speed=max_tcp_speed),
            period=PERIOD,
            joint_damping=2.0,
            driver_adds_gravity=adds_gravity,
        )
        self.plant = CONTROL.plant
        self.context = self.system.CreateDefaultContext()
        self.q0 = self.plant.GetPositions(self.plant.CreateDefaultContext())
        self.n_act = self.system.GetInputPort("actuation").size()
        self.actuation(np.zeros(self.n_act))
        self.state(self.q0, np.zeros(len(self.q0)))
        self.system.GetInputPort("status_utime").FixValue(self.context, [math.nan])
        self.press(0.0, 0.0)
        self.simulator = Simulator(self.system, self.context)
        self.utime = 0

    def actuation(self, tau):
        self.system.GetInputPort("actuation").FixValue(self.context, np.asarray(tau, dtype=float))

    def state(self, q, v):
        self.system.GetInputPort("robot_state").FixValue(self.context, np.concatenate([q, v]))

    def press(self, estop, reset):
        self.system.GetInputPort("estop").FixValue(self.context, [estop])
        self.system.GetInputPort("estop_reset").FixValue(self.context, [reset])

    def status(self):
        self.utime += int(PERIOD * 1e6)
        self.system.GetInputPort("status_utime").FixValue(self.context, [float(self.utime)])

    def run(self, periods: int, *, fresh: bool = True):
        for _ in range(periods):
            if fresh:
                self.status()
            self.simulator.AdvanceTo(self.context.get_time() + PERIOD)

    @property
    def summary(self) -> dict:
        return self.system.GetOutputPort("summary").Eval(self.context)

    @property
    def command(self) -> np.ndarray:
        return self.system.GetOutputPort("command").Eval(self.context)

    def gravity_hold(self, q) -> np.ndarray:
        context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, q)
        return -self.plant.MakeActuationMatrix().T @ self.plant.CalcGravityGeneralizedForces(context)

    def arm(self, values) -> np.ndarray:
        return np.asarray(values)[~self.system._finger]


def test_a_fresh_valid_status_passes_the_controllers_torques():
    bench = Bench()
    tau = np.linspace(-1.0, 1.0, bench.n_act)
    bench.actuation(tau)
    bench.run(3)
    assert bench.summary["holding"] == "none" and bench.summary["holds"] == 0
    np.testing.assert_allclose(bench.command, tau)


def test_before_any_status_it_holds_gravity_at_the_start_configuration():
    bench = Bench()
    bench.actuation(np.full(bench.n_act, 5.0))
    bench.run(2, fresh=False)
    assert bench.summary["holding"] == "no_status"
    np.testing.assert_allclose(bench.arm(bench.command), bench.arm(bench.gravity_hold(bench.q0)), atol=1e-9)


def test_a_status_that_stops_holds_within_three_status_periods():
    bench = Bench()
    bench.run(5)
    stopped = bench.context.get_time()
    for _ in range(5):
        bench.run(1, fresh=False)
        if bench.summary["holding"] == "stale_status":
            break
    assert bench.summary["holding"] == "stale_status"
    assert bench.context.get_time() - stopped <= 3 * PERIOD + 1e-9
    assert bench.summary["holds"] == 1 and bench.summary["stale_status_s"] > 0
    bench.run(1)  # fresh again: released
    assert bench.summary["holding"] == "none"


def test_a_non_finite_status_holds_gravity_at_the_last_valid_configuration():
    bench = Bench()
    q = bench.q0 + 0.1
    bench.state(q, np.zeros(len(q)))
    bench.run(2)
    bad = q.copy()
    bad[2] = np.nan
    bench.state(bad, np.zeros(len(q)))
    bench.run(1)
    assert bench.summary["holding"] == "status_nonfinite"
    np.testing.assert_allclose(bench.arm(bench.command), bench.arm(bench.gravity_hold(q)), atol=1e-9)
    assert np.all(np.isfinite(bench.command))


def test_a_position_beyond_the_joint_limits_is_out_of_range():
    bench = Bench()
    q = bench.q0.copy()
    q[0] = bench.plant.GetPositionUpperLimits()[0] + 0.2
    bench.state(q, np.zeros(len(q)))
    bench.run(1)
    assert bench.summary["holding"] == "status_out_of_range"


def test_an_arm_joint_over_its_speed_limit_holds_until_it_slows_below_half_of_it():
    bench = Bench()
    bench.run(2)
    limit = bench.plant.GetVelocityUpperLimits()[CONTROL.arm_velocity_indices[0]]
    v = np.zeros(len(bench.q0))
    v[CONTROL.arm_velocity_indices[0]] = 1.1 * limit
    bench.state(bench.q0, v)
    bench.run(1)
    assert bench.summary["holding"] in ("overspeed", "tcp_overspeed")
    v[CONTROL.arm_velocity_indices[0]] = 0.7 * limit  # below the limit, above half of it
    bench.state(bench.q0, v)
    bench.run(1)
    assert bench.summary["holding"] != "none"
    bench.state(bench.q0, np.zeros(len(v)))
    bench.run(1)
    assert bench.summary["holding"] == "none" and bench.summary["holds"] == 1


def test_the_tool_centre_point_faster_than_its_limit_holds_with_damping_against_the_motion():
    bench = Bench(max_tcp_speed=0.05)
    v = np.zeros(len(bench.q0))
    v[CONTROL.arm_velocity_indices[1]] = 0.5  # the shoulder: the TCP moves about 0.3 m/s
    bench.state(bench.q0, v)
    bench.run(1)
    assert bench.summary["holding"] == "tcp_overspeed"
    braking = bench.arm(bench.command - bench.gravity_hold(bench.q0))
    assert braking[1] < 0  # the damping opposes the joint's motion


def test_the_estop_latches_until_it_is_released_and_reset():
    bench = Bench()
    bench.run(2)
    bench.press(1.0, 0.0)
    bench.run(1)
    assert bench.summary["holding"] == "estop" and bench.summary["estops"] == 1
    bench.press(1.0, 1.0)  # a reset while it is still pressed does nothing
    bench.run(2)
    assert bench.summary["holding"] == "estop"
    bench.press(0.0, 0.0)  # released, not reset
    bench.run(2)
    assert bench.summary["holding"] == "estop"
    bench.press(0.0, 1.0)
    bench.run(1)
    assert bench.summary["holding"] == "none" and bench.summary["estops"] == 1


def test_the_fingers_go_on_with_the_hands_controller_in_a_hold_the_status_supports_and_keep_their_torques_otherwise():
    bench = Bench()
    fingers = bench.system._finger
    tau = np.where(fingers, 0.3, 1.0)
    bench.actuation(tau)
    bench.run(2)
    bench.press(1.0, 0.0)
    bench.actuation(np.where(fingers, 0.5, 1.0))
    bench.run(1)
    np.testing.assert_allclose(bench.command[fingers], 0.5)  # e-stop: the status is valid, the hand's PD goes on
    bench.press(0.0, 1.0)
    bench.run(1)
    bench.run(4, fresh=False)  # stale: the last fingers' torques of a valid status
    bench.actuation(np.where(fingers, 0.9, 1.0))
    assert bench.summary["holding"] == "stale_status"
    np.testing.assert_allclose(bench.command[fingers], 0.5)


def test_with_a_driver_that_adds_gravity_the_command_leaves_it_out_and_the_hold_is_damping_only():
    bench = Bench(adds_gravity=True)
    tau = np.full(bench.n_act, 0.5)
    bench.actuation(tau)
    bench.run(2)
    np.testing.assert_allclose(bench.command, tau - bench.gravity_hold(bench.q0), atol=1e-9)
    bench.run(4, fresh=False)
    assert bench.summary["holding"] == "stale_status"
    np.testing.assert_allclose(bench.arm(bench.command), 0.0, atol=1e-12)  # no velocity it trusts: nothing to damp


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=1, max_size=1), st.sampled_from(["fresh", "stale", "estop"]))
def test_every_command_stays_within_the_effort_limits(scale, mode):
    bench = Bench()
    rng = np.random.default_rng(abs(int(scale[0])) % 1000)
    bench.actuation(scale[0] * rng.standard_normal(bench.n_act))
    bench.run(2)
    if mode == "stale":
        bench.run(4, fresh=False)
    if mode == "estop":
        bench.press(1.0, 0.0)
        bench.run(1)
    effort = bench.system._effort
    assert np.all(np.abs(bench.command) <= effort + 1e-12)
    if mode == "fresh" and np.any(
        np.abs(bench.system.GetInputPort("actuation").Eval(bench.context)[~bench.system._finger]) > effort[~bench.system._finger]
    ):
        assert bench.summary["clipped"] >= 1


@pytest.mark.parametrize("reason", ["stale", "nonfinite"])
def test_a_hold_on_an_untrusted_status_does_not_damp_with_its_velocity(reason):
    bench = Bench()
    bench.run(2)
    v = np.full(len(bench.q0), 0.2)
    if reason == "nonfinite":
        bench.state(bench.q0 * np.nan, v)
        bench.run(1)
    else:
        bench.state(bench.q0, v)
        bench.run(4, fresh=False)
    np.testing.assert_allclose(bench.arm(bench.command), bench.arm(bench.gravity_hold(bench.q0)), atol=1e-9)
