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


def test_every_joints_gains_are_stable_at_the_plants_step_on_its_own_inertia(setup):
    from sct_drake.control.posture import DAMPING_PER_STIFFNESS, STIFFNESS_PER_EFFORT

    control, controller = setup
    plant, law = control.plant, controller.law
    h = control.scenario.plant_config.time_step
    inertia = 1.0 / np.diag(np.linalg.inv(plant.CalcMassMatrix(plant.CreateDefaultContext())))
    a, c = law.damping * h / inertia, law.stiffness * h**2 / inertia
    assert np.all(a <= 1.0 + 1e-12) and np.all(c <= 1.0 + 1e-12)  # inside a < 2, c < 4 - 2a
    # Where the effort-scaled gains are stable already (the arm's joints) they stand; the light fingers' damping is cut.
    effort = plant.MakeActuationMatrix() @ law.effort_limits
    arm = np.asarray(control.arm_velocity_indices)
    np.testing.assert_allclose(law.stiffness, STIFFNESS_PER_EFFORT * effort)
    np.testing.assert_allclose(law.damping[arm], DAMPING_PER_STIFFNESS * STIFFNESS_PER_EFFORT * effort[arm])
    assert np.any(law.damping < DAMPING_PER_STIFFNESS * STIFFNESS_PER_EFFORT * effort - 1e-9)


def test_a_light_joint_held_by_the_law_settles_instead_of_ringing_up():
    # One 0.25 kg wrist on a 20 Nm actuator (Alex's gripper yaw): the effort-scaled gains ring up at a 4 ms step.
    from types import SimpleNamespace

    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.control.posture import JointPostureLaw

    urdf = (
        '<robot name="w"><link name="base"/><link name="wrist"><inertial><mass value="0.25"/>'
        '<inertia ixx="7e-5" iyy="7e-5" izz="3e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="yaw" type="revolute"><parent link="base"/><child link="wrist"/><axis xyz="0 0 1"/>'
        '<limit lower="-2" upper="2" effort="20" velocity="25"/></joint>'
        '<transmission name="t"><type>transmission_interface/SimpleTransmission</type><joint name="yaw"/><actuator name="m"/></transmission></robot>'
    )
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.Finalize()
    scenario = load_scenario("mug_table")  # its plant_config: the 4 ms step
    law = JointPostureLaw(SimpleNamespace(plant=plant, scenario=scenario))  # the law reads these two
    h, inertia = scenario.plant_config.time_step, 3e-5
    q, v = 0.1, 0.0
    for _ in range(200):  # the explicit step the discrete plant takes
        tau = np.clip(law.stiffness[0] * (0.0 - q) - law.damping[0] * v, -20, 20)
        v += h * tau / inertia
        q += h * v
    assert abs(q) < 1e-3 and abs(v) < 1e-2
