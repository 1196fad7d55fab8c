"""The world's mismatched actuators and encoders (sct_drake.systems.mismatch), with FixValue."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from sct_drake.systems.mismatch import (
    ENCODER_NOISE_STREAM,
    MAX_FRICTION_STEP_FRACTION,
    MIN_STICTION_SPEED,
    EncoderNoise,
    MismatchedActuation,
    period_noise,
    stiction_speeds,
)

PERIOD = 0.004


def _actuation_after(system, commands, v=None):
    """The output after each of ``commands`` was the input over one period (its update at the period's start)."""
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    v = np.zeros(system.n) if v is None else np.asarray(v, dtype=float)
    system.GetInputPort("plant_state").FixValue(context, np.concatenate([np.zeros(system.n), v]))
    outputs = []
    for k, command in enumerate(commands):
        system.GetInputPort("arm_torques").FixValue(context, np.asarray(command, dtype=float))
        simulator.AdvanceTo(k * PERIOD + PERIOD / 2)  # the update at k * PERIOD has taken the command
        outputs.append(system.GetOutputPort("arm_torques").Eval(context).copy())
    return outputs


def test_without_delay_noise_or_friction_the_command_passes_unchanged():
    system = MismatchedActuation(2, 4, [2, 3], period=PERIOD)
    outputs = _actuation_after(system, [[1.0, -2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(outputs[0], [1.0, -2.0])
    np.testing.assert_array_equal(outputs[1], [3.0, 4.0])


@pytest.mark.parametrize("delay", [1, 3])
def test_a_delay_of_n_periods_applies_the_command_of_n_periods_before(delay):
    # As in the diagram: the controller's held torque changes at its update at k * PERIOD, which
    # this system's update of the same instant does not see yet; without the system the plant
    # would get commands[k] over period k, with it commands[k - delay].
    system = MismatchedActuation(2, 4, [2, 3], period=PERIOD, delay_periods=delay)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("plant_state").FixValue(context, np.zeros(4))
    system.GetInputPort("arm_torques").FixValue(context, np.zeros(2))
    simulator.AdvanceTo(PERIOD / 2)  # period 0: before any command
    commands = [[float(k), -float(k)] for k in range(1, 9)]
    for k, command in enumerate(commands):
        system.GetInputPort("arm_torques").FixValue(context, np.asarray(command))  # the controller's torque of period k
        simulator.AdvanceTo((k + 1) * PERIOD + PERIOD / 2)  # period k + 1 ...
        applied = system.GetOutputPort("arm_torques").Eval(context)
        expected = [0.0, 0.0] if k + 1 < delay else commands[k + 1 - delay]  # ... applies the command of period k + 1 - delay
        np.testing.assert_array_equal(applied, expected)


def test_coulomb_friction_opposes_the_joint_velocity_and_saturates_at_its_level():
    system = MismatchedActuation(2, 4, [2, 3], period=PERIOD, coulomb=[1.5, 0.5], stiction_speed=[0.01, 0.01])
    (output,) = _actuation_after(system, [[0.0, 0.0]], v=(2.0, -2.0))
    np.testing.assert_allclose(output, [-1.5, 0.5], rtol=1e-6)
    (still,) = _actuation_after(system, [[0.0, 0.0]], v=(0.0, 0.0))
    np.testing.assert_array_equal(still, [0.0, 0.0])


def test_torque_noise_is_the_same_for_the_same_seed_and_differs_for_another():
    def noise(seed):
        system = MismatchedActuation(3, 6, [3, 4, 5], period=PERIOD, noise_std=0.2, seed=seed)
        return np.array(_actuation_after(system, [[0.0] * 3] * 4))

    a, b, c = noise(4), noise(4), noise(5)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.all(np.abs(a) < 5 * 0.2) and np.any(a != 0.0)


def test_stiction_speed_keeps_the_friction_slope_within_the_explicit_step_bound():
    coulomb, inertia, dt = np.array([0.0, 1.0, 5.0]), np.array([0.01, 0.01, 0.2]), 0.004
    v_s = stiction_speeds(coulomb, inertia, dt)
    assert np.all(v_s >= MIN_STICTION_SPEED)
    assert np.all(coulomb / v_s <= MAX_FRICTION_STEP_FRACTION * inertia / dt + 1e-12)


def test_encoder_noise_touches_only_the_listed_positions_and_is_held_for_a_period():
    system = EncoderNoise(6, [0, 2], period=PERIOD, std=1e-3, seed=9)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    x = np.arange(6, dtype=float)
    system.GetInputPort("robot_state").FixValue(context, x)
    simulator.AdvanceTo(PERIOD / 4)
    first = system.GetOutputPort("robot_state").Eval(context).copy()
    simulator.AdvanceTo(PERIOD * 3 / 4)
    np.testing.assert_array_equal(system.GetOutputPort("robot_state").Eval(context), first)
    np.testing.assert_array_equal(first[[1, 3, 4, 5]], x[[1, 3, 4, 5]])
    np.testing.assert_allclose(first[[0, 2]] - x[[0, 2]], period_noise(9, ENCODER_NOISE_STREAM, 0, 2, 1e-3))
    simulator.AdvanceTo(PERIOD * 5 / 4)
    assert not np.array_equal(system.GetOutputPort("robot_state").Eval(context), first)
