"""JointPostureController alone, with fixed inputs."""

import numpy as np
import pytest

from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.posture import JointPostureController


@pytest.fixture(scope="module")
def setup():
    control = make_control_plant(load_scenario("mug_table"))
    controller = JointPostureController(control)
    return control, controller


def _evaluate(controller, q, v, q_desired):
    context = controller.CreateDefaultContext()
    controller.GetInputPort("robot_state").FixValue(context, np.concatenate([q, v]))
    controller.GetInputPort("desired_positions").FixValue(context, q_desired)
    return controller.GetOutputPort("actuation").Eval(context)


def test_at_the_desired_posture_at_rest_it_outputs_gravity_compensation(setup):
    control, controller = setup
    plant = control.plant
    context = plant.CreateDefaultContext()
    q = plant.GetPositions(context)
    u = _evaluate(controller, q, np.zeros_like(q), q)
    expected = plant.MakeActuationMatrix().T @ -plant.CalcGravityGeneralizedForces(context)
    np.testing.assert_allclose(u, expected, atol=1e-9)
    assert np.linalg.norm(u) > 1.0  # the arm is not weightless


def test_a_position_error_adds_a_restoring_torque(setup):
    control, controller = setup
    q = control.plant.GetDefaultPositions()
    v = np.zeros_like(q)
    base = _evaluate(controller, q, v, q)
    q_desired = q.copy()
    q_desired[control.arm_position_indices[3]] += 0.01
    pushed = _evaluate(controller, q, v, q_desired)
    delta = pushed - base
    assert delta[3] > 0 and np.count_nonzero(np.abs(delta) > 1e-12) == 1


def test_velocity_is_damped(setup):
    control, controller = setup
    q = control.plant.GetDefaultPositions()
    v = np.zeros_like(q)
    v[1] = 0.5
    assert (_evaluate(controller, q, v, q) - _evaluate(controller, q, 0 * v, q))[1] < 0


def test_torques_are_clipped_to_the_effort_limits(setup):
    control, controller = setup
    q = control.plant.GetDefaultPositions()
    u = _evaluate(controller, q, np.zeros_like(q), q + 3.0)
    np.testing.assert_allclose(np.abs(u), controller.effort_limits)
