"""RobotActuation alone: arm and finger torques land on the actuators of their joints.

Besides the mug_table scenario (whose joint lists follow the model's actuator order), a variant
lists the arm and hand joints in a shuffled order, so a mapping by position instead of by joint
would be caught.
"""

import dataclasses

import numpy as np
import pytest

from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.actuation import RobotActuation

ARM_ORDER = [3, 0, 7, 1, 6, 2, 5, 4]
HAND_ORDER = [2, 0, 1]


def _shuffled(scenario):
    robot = scenario.robot
    shuffled = dataclasses.replace(
        robot,
        arm_joints=[robot.arm_joints[i] for i in ARM_ORDER],
        start_configuration=[robot.start_configuration[i] for i in ARM_ORDER],
        hand_joints=[robot.hand_joints[i] for i in HAND_ORDER],
        hand_open=[robot.hand_open[i] for i in HAND_ORDER],
        hand_closed=[robot.hand_closed[i] for i in HAND_ORDER],
        hand_squeeze=[robot.hand_squeeze[i] for i in HAND_ORDER],
    )
    return dataclasses.replace(scenario, robot=shuffled)


@pytest.fixture(scope="module", params=["model order", "shuffled order"])
def handles(request):
    scenario = load_scenario("mug_table")
    if request.param == "shuffled order":
        scenario = _shuffled(scenario)
    return make_control_plant(scenario)


def _actuation(handles, arm, hand):
    system = RobotActuation(handles)
    context = system.CreateDefaultContext()
    system.GetInputPort("arm_torques").FixValue(context, arm)
    system.GetInputPort("finger_torques").FixValue(context, hand)
    return system.GetOutputPort("actuation").Eval(context).copy()


def test_each_torque_lands_on_the_actuator_of_its_joint(handles):
    plant = handles.plant
    arm = 1.0 + np.arange(len(handles.arm_joints))  # 1, 2, ...
    hand = 101.0 + np.arange(len(handles.hand_joints))  # 101, 102, ...
    by_joint = {joint.name(): value for joint, value in zip(handles.arm_joints, arm)}
    by_joint |= {joint.name(): value for joint, value in zip(handles.hand_joints, hand)}
    indices = plant.GetJointActuatorIndices(handles.robot)
    expected = np.array([by_joint[plant.get_joint_actuator(i).joint().name()] for i in indices])
    u = _actuation(handles, arm, hand)
    np.testing.assert_array_equal(u, expected)
    assert len(u) == plant.num_actuators(handles.robot) == len(by_joint)


def test_the_actuation_produces_each_torque_on_its_joint_velocity(handles):
    plant = handles.plant
    arm = np.linspace(-4.0, 4.0, len(handles.arm_joints))
    hand = np.array([0.5, -0.25, 0.125])
    generalized = plant.MakeActuationMatrix() @ _actuation(handles, arm, hand)  # tau = B u
    for joint, value in zip(handles.arm_joints + handles.hand_joints, np.concatenate([arm, hand])):
        assert generalized[joint.velocity_start()] == value, joint.name()


def test_the_shuffled_scenario_really_reorders_the_joints():
    model = make_control_plant(load_scenario("mug_table"))
    shuffled = make_control_plant(_shuffled(load_scenario("mug_table")))
    assert [j.name() for j in shuffled.arm_joints] == [model.arm_joints[i].name() for i in ARM_ORDER]
    assert [j.name() for j in shuffled.hand_joints] != [j.name() for j in model.hand_joints]
