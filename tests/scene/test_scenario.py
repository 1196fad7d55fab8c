"""Scenario files: every one loads, and mistakes fail with one line naming the field or file."""

import re

import pytest

from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import PACKAGE_ROOT, ScenarioError, available_scenarios, load_scenario, load_scenario_from_string

REQUIRED_SCENARIOS = {"mug_table", "container_shelf", "container_sideboard", "drawer_h", "drawer_v"}


def test_required_scenarios_are_shipped():
    assert REQUIRED_SCENARIOS <= set(available_scenarios())


#: Arm joints of each robot model the scenarios use: the EDAN-like arm, the Kinova JACO2.
ARM_DOFS = {"edan/edan.urdf": 8, "jaco2/jaco2.urdf": 7}


@pytest.mark.parametrize("name", available_scenarios())
def test_every_scenario_loads_with_its_robots_arm(name):
    scenario = load_scenario(name)
    dofs = [n for model, n in ARM_DOFS.items() if scenario.robot.model.endswith(model)]
    assert dofs, f"{name}: unknown robot model {scenario.robot.model}"
    assert len(scenario.robot.arm_joints) == dofs[0]
    # A start configuration for every arm joint, or a start pose solved by IK when built.
    assert len(scenario.robot.start_configuration) == dofs[0] or (scenario.robot.start_pose and not scenario.robot.start_configuration)
    assert scenario.objects


def _mug_table_text():
    with open(load_scenario("mug_table").source) as file:
        return file.read()


def _load_modified(old, new):
    text = _mug_table_text()
    assert old in text
    return load_scenario_from_string(text.replace(old, new, 1), source="bad.yaml")


def test_unknown_field_is_named():
    with pytest.raises(ScenarioError, match=r"bad.yaml: unknown field .*'wheels'"):
        _load_modified("virtual_walls: true", "virtual_walls: true\nwheels: 4")


def test_missing_model_file_is_named():
    with pytest.raises(ScenarioError, match=r"objects\[1\].model.*not found.*nomug.sdf"):
        _load_modified("objects/mug.sdf", "objects/nomug.sdf")


def test_unknown_object_class_is_named():
    with pytest.raises(ScenarioError, match=r"objects\[1\].object_class.*'teapot'"):
        _load_modified("object_class: mug", "object_class: teapot")


def test_start_joint_outside_its_limits_is_named_when_the_plant_is_built():
    scenario = _load_modified("start_configuration: [-0.846,", "start_configuration: [-3.5,")
    with pytest.raises(ScenarioError, match=r"robot.start_configuration\[0\].*-3.5.*edan_joint_0"):
        PlanningModel(scenario)


def test_wrong_number_of_start_values_is_named():
    with pytest.raises(ScenarioError, match=r"robot.start_configuration.*7 values for 8"):
        _load_modified("start_configuration: [-0.846,", "start_configuration: [")


def test_unknown_joint_name_is_named():
    scenario = _load_modified("edan_joint_3,", "edan_joint_33,")
    with pytest.raises(ScenarioError, match=r"robot.arm_joints\[3\].*edan_joint_33"):
        PlanningModel(scenario)


def test_malformed_yaml_is_one_line():
    with pytest.raises(ScenarioError) as error:
        load_scenario_from_string("robot: [1, 2\n", source="broken.yaml")
    assert "broken.yaml" in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("time_step: 0.004", "time_step: fast", r"field 'plant_config.time_step' must be a number, got 'fast'"),
        ("start_configuration: [-0.846,", "start_configuration: [abc,", r"field 'robot.start_configuration\[0\]' must be a number, got 'abc'"),
        ("virtual_walls: true", "virtual_walls: true\nobstacles: 3", r"field 'obstacles' must be a list, got 3"),
        ("fixed: true", "fixed: [1]", r"field 'objects\[0\].fixed' must be true or false, got list"),
        ("pose: {xyz: [1.05, -0.42, 0.72]", "pose: {xyz: 1.05", r"field 'objects\[1\].pose.xyz' must be a list, got 1.05"),
    ],
)
def test_a_value_of_the_wrong_type_is_named_by_its_field(old, new, expected):
    with pytest.raises(ScenarioError, match=r"^bad.yaml: " + expected + "$"):
        _load_modified(old, new)


def test_arm_joints_given_one_string_names_the_field_instead_of_splitting_it_into_letters():
    with pytest.raises(ScenarioError, match=r"^bad.yaml: field 'robot.arm_joints' must be a list, got 'some_string'$"):
        _load_modified(
            "arm_joints: [edan_joint_0, edan_joint_1, edan_joint_2, edan_joint_3, edan_joint_4, edan_joint_5, edan_joint_6, edan_joint_7]",
            "arm_joints: some_string",
        )


def test_numbers_written_without_a_dot_still_load():
    # PyYAML reads 4e-3 as a string; the typed loader converts it, and so the type check lets it pass
    scenario = _load_modified("time_step: 0.004", "time_step: 4e-3")
    assert scenario.plant_config.time_step == 0.004


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "xyz: [1.05, -0.42, 0.72], rpy_deg: [0, 0, 0]",
            "xyz: [1.05, -0.42, 0.72], rpy_deg: [0, 0, 1e300]",
            r"field 'objects\[1\].pose.rpy_deg' holds an angle of 1e\+300 degrees",
        ),
        (
            "xyz: [1.05, -0.42, 0.72], rpy_deg: [0, 0, 0]",
            "xyz: [1.05, -0.42, 0.72], rpy_deg: [-10000.5, 0, 0]",
            r"field 'objects\[1\].pose.rpy_deg' holds an angle of 1e\+04 degrees",
        ),
        (
            "mount_joints: [edan_joint_0]",
            "mount_joints: [edan_joint_0]\n  end_effector_offset: {rpy_deg: [0, 2.0e4, 0]}",
            r"field 'robot.end_effector_offset.rpy_deg' holds an angle of 2e\+04 degrees",
        ),
    ],
)
def test_an_orientation_beyond_1e4_degrees_is_refused_like_a_far_position(old, new, expected):
    with pytest.raises(ScenarioError, match=r"^bad.yaml: " + expected + r" \(at most 10000 in magnitude\)$"):
        _load_modified(old, new)


def test_orientations_up_to_1e4_degrees_load():
    scenario = _load_modified("xyz: [1.05, -0.42, 0.72], rpy_deg: [0, 0, 0]", "xyz: [1.05, -0.42, 0.72], rpy_deg: [-10000, 720, 10000]")
    assert scenario.objects[1].pose.rpy_deg == [-10000, 720, 10000]


def test_a_joint_listed_twice_is_named():
    with pytest.raises(ScenarioError, match=r"robot.arm_joints\[3\]': joint 'edan_joint_2' is already listed in robot.arm_joints"):
        _load_modified("edan_joint_3,", "edan_joint_2,")
    with pytest.raises(ScenarioError, match=r"robot.hand_joints\[0\]': joint 'edan_joint_7' is already listed in robot.arm_joints"):
        _load_modified("hand_joints: [edan_thumb_joint,", "hand_joints: [edan_joint_7,")


def test_unknown_scenario_name_lists_the_known_ones():
    with pytest.raises(ScenarioError, match="unknown scenario 'kitchen'.*mug_table"):
        load_scenario("kitchen")


def test_package_hard_codes_no_name_of_the_edan_model():
    # The robot is whatever the scenario names: no joint, link or frame name of the model in code.
    offenders = [p.name for p in PACKAGE_ROOT.rglob("*.py") if re.search(r"edan_", p.read_text())]
    assert offenders == []


@pytest.mark.parametrize(
    "speeds, message",
    [
        ([0.2, 0.2], "field 'robot.hand_speed' has 2 values for 3 hand joints"),
        ([0.2, 0.0, 0.2], "field 'robot.hand_speed[1]' must be a positive speed"),
    ],
)
def test_a_hand_speed_of_the_wrong_length_or_not_positive_is_refused_naming_the_field(speeds, message):
    squeeze = "  hand_squeeze: [4.0, 2.0, 2.0]"
    with pytest.raises(ScenarioError, match=re.escape(message)):
        _load_modified(squeeze, f"{squeeze}\n  hand_speed: {speeds}")
