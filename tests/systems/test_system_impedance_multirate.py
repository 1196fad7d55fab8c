"""CartesianImpedanceController with the opt-in multi-rate law (``control.impedance.model_period``):
the mass-matrix terms made every model period and held, the pose, Jacobian, gravity and feedback
every period; FixValue inputs, a Simulator on the system alone."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from sct_drake.control.gains import impedance_gains_for
from sct_drake.control.impedance import CartesianImpedanceLaw, HeldModel
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.settings import ImpedanceGains
from sct_drake.systems.impedance import CartesianImpedanceController

CONTROL = make_control_plant(load_scenario("mug_table"))
PERIOD = ImpedanceGains().period
HOLD = 5  # periods per model update


def _controller(model_period):
    return CartesianImpedanceController(CONTROL, dataclasses.replace(ImpedanceGains(), model_period=model_period))


def _inputs(controller, context, q_offset=0.0, v=0.0):
    plant = CONTROL.plant
    q = plant.GetDefaultPositions()
    q[CONTROL.arm_position_indices] += q_offset
    velocities = np.zeros(plant.num_velocities())
    velocities[CONTROL.arm_velocity_indices] = v
    x = np.concatenate([q, velocities])
    scratch = plant.CreateDefaultContext()
    plant.SetPositions(scratch, plant.GetDefaultPositions())
    X = CONTROL.end_effector_frame.CalcPoseInWorld(scratch)
    X_desired = RigidTransform(X.rotation(), X.translation() + [0.02, -0.01, 0.015])
    q_posture = plant.GetDefaultPositions()[CONTROL.arm_position_indices] + 0.05
    controller.GetInputPort("robot_state").FixValue(context, x)
    controller.GetInputPort("desired_pose").FixValue(context, X_desired)
    controller.GetInputPort("nullspace_posture").FixValue(context, q_posture)
    return x, X_desired, q_posture


def _torques_over(controller, states, periods):
    """The held torques after each update, the robot's state changing per update (``states(k)``: offset, speed)."""
    context = controller.CreateDefaultContext()
    simulator = Simulator(controller, context)
    out = []
    for k in range(periods):
        _inputs(controller, context, *states(k))
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        out.append(controller.GetOutputPort("arm_torques").Eval(context).copy())
    return np.array(out)


def test_a_model_period_of_one_period_is_the_full_law_bit_for_bit():
    moving = lambda k: (0.003 * k, 0.2)  # noqa: E731
    np.testing.assert_array_equal(_torques_over(_controller(PERIOD), moving, 8), _torques_over(_controller(None), moving, 8))


def test_the_held_law_is_the_full_law_at_its_model_updates_and_uses_the_held_terms_between():
    law = CartesianImpedanceLaw(CONTROL, impedance_gains_for(CONTROL, ImpedanceGains()))
    moving = lambda k: (0.004 * k, 0.3)  # noqa: E731
    held = _torques_over(_controller(HOLD * PERIOD), moving, 2 * HOLD + 1)
    full = _torques_over(_controller(None), moving, 2 * HOLD + 1)
    for k in (0, HOLD, 2 * HOLD):  # model updates: the full law
        np.testing.assert_allclose(held[k], full[k], rtol=0, atol=1e-9)
    # Between: N and B from the last model update, the pose, J and gravity of the current state.
    controller = _controller(None)
    context = controller.CreateDefaultContext()
    model = HeldModel()
    x0, X_desired, q_posture = _inputs(controller, context, *moving(HOLD))
    law.torques_held(law.create_context(), x0, X_desired, q_posture, model, True)
    x, _, _ = _inputs(controller, context, *moving(HOLD + 2))
    expected = law.torques_held(law.create_context(), x, X_desired, q_posture, model, False)
    np.testing.assert_allclose(held[HOLD + 2], expected, rtol=0, atol=1e-9)
    assert np.max(np.abs(held[HOLD + 2] - full[HOLD + 2])) > 1e-6  # the held terms do differ from fresh ones


def test_at_a_fixed_state_the_held_law_gives_the_full_laws_torques():
    still = lambda k: (0.01, 0.0)  # noqa: E731
    np.testing.assert_allclose(_torques_over(_controller(HOLD * PERIOD), still, 7), _torques_over(_controller(None), still, 7), atol=1e-9)


def test_the_held_terms_are_per_context_and_made_again_when_time_goes_back():
    controller = _controller(HOLD * PERIOD)
    first, second = controller.CreateDefaultContext(), controller.CreateDefaultContext()
    _inputs(controller, first)
    Simulator(controller, first).AdvanceTo(0.5 * PERIOD)
    _inputs(controller, second, 0.02)
    Simulator(controller, second).AdvanceTo(0.5 * PERIOD)
    law = controller.law
    x, X_desired, q_posture = _inputs(controller, controller.CreateDefaultContext(), 0.02)
    np.testing.assert_allclose(
        controller.GetOutputPort("arm_torques").Eval(second), law.torques(law.create_context(), x, X_desired, q_posture), atol=1e-9
    )
    model = HeldModel()
    model.terms, model.time = (np.eye(8), np.eye(8)), 1.0
    assert not model.due(1.0 + 2 * PERIOD, HOLD * PERIOD, PERIOD) and model.due(1.0 + HOLD * PERIOD, HOLD * PERIOD, PERIOD)
    assert model.due(0.5, HOLD * PERIOD, PERIOD)  # a new run in the same context


def test_a_nonfinite_state_gives_zero_torques_with_the_held_law_too():
    controller = _controller(HOLD * PERIOD)
    context = controller.CreateDefaultContext()
    x, _, _ = _inputs(controller, context)
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(0.5 * PERIOD)
    x[0] = np.nan
    controller.GetInputPort("robot_state").FixValue(context, x)
    simulator.AdvanceTo(1.5 * PERIOD)
    np.testing.assert_array_equal(controller.GetOutputPort("arm_torques").Eval(context), 0.0)
    assert controller.GetOutputPort("faults").Eval(context) == {"state_nonfinite": 1}


@pytest.mark.parametrize("model_period", [None, HOLD * PERIOD])
def test_the_scenario_setting_reaches_the_controller(model_period):
    assert _controller(model_period).gains.model_period == model_period
