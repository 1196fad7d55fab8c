"""Vendor descriptions as their packages ship them load and plan: a Gazebo URDF that welds itself
to a ``world`` link and declares a transmission per hardware interface, continuous joints, links
that overlap by design (filtered by ``robot.collision_filters``), a hand whose parts sit
millimetres apart, a ``start_pose`` for the ``model`` command; what cannot be built is a one-line
error that names the cause."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from test_vendor_robot import scenario_file, vendor_arm

from sct_drake.planning import PlanningModel, PlanningSubsystem
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import ScenarioError, load_scenario

JOINTS = ["acme_joint_0", "acme_joint_1", "acme_joint_2"]


def _edit_urdf(package, old: str, new: str) -> None:
    urdf = package / "urdf" / "acme.urdf"
    text = urdf.read_text()
    assert old in text
    urdf.write_text(text.replace(old, new, 1))


def _make_continuous(package, i: int) -> None:
    """Joint ``i`` of the test arm as a vendor's continuous joint: no lower or upper limit."""
    urdf = package / "urdf" / "acme.urdf"
    text = urdf.read_text()
    head = f'<joint name="acme_joint_{i}" type="revolute">'
    start = text.index(head)
    end = text.index("</joint>", start)
    block = text[start:end].replace(head, f'<joint name="acme_joint_{i}" type="continuous">').replace('lower="-2.5" upper="2.5"', "")
    urdf.write_text(text[:start] + block + text[end:])


def _transmission(name: str, joint: str, interface: str) -> str:
    return (
        f'<transmission name="{name}"><type>transmission_interface/SimpleTransmission</type>'
        f'<joint name="{joint}"><hardwareInterface>hardware_interface/{interface}</hardwareInterface></joint>'
        f'<actuator name="{joint}_motor"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>'
    )


def test_a_gazebo_urdf_welded_to_its_own_world_link_with_a_transmission_per_interface_loads_at_the_mount(tmp_path):
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    extra = '<link name="world"/><joint name="world_joint" type="fixed"><parent link="world"/><child link="acme_base"/></joint>'
    for joint in JOINTS:
        extra += "".join(_transmission(f"{joint}_{kind}", joint, kind) for kind in ("PositionJointInterface", "EffortJointInterface"))
    _edit_urdf(package, "\n</robot>", extra + "\n</robot>")
    scenario = load_scenario(scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1]))
    control = make_control_plant(scenario)
    assert control.plant.num_actuators() == 3  # one per joint, the first transmission's
    X_base = control.plant.GetFrameByName("acme_base").CalcPoseInWorld(control.plant.CreateDefaultContext())
    assert X_base.IsNearlyEqualTo(RigidTransform(RollPitchYaw(0, 0, np.pi / 2), [0.2, 0.0, 0.5]), 1e-12)  # the scenario's mount
    assert '<link name="world"/>' in (package / "urdf" / "acme.urdf").read_text()  # the vendor's file is untouched
    assert len(PlanningSubsystem(scenario).connector.arm()) == 3  # the planner's model loads it too


def test_a_mount_that_closes_a_loop_through_the_robot_is_a_one_line_error_naming_the_cause(tmp_path):
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    path = scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1])
    (tmp_path / "bad.yaml").write_text(open(path).read().replace("mount_frame: world", "mount_frame: acme::acme_link_2"))
    with pytest.raises(ScenarioError) as error:
        make_control_plant(load_scenario(str(tmp_path / "bad.yaml")))
    assert "the plant cannot be built" in str(error.value) and "robot.base_frame 'acme_base'" in str(error.value)
    assert "\n" not in str(error.value)


def _with_overlapping_sublink(tmp_path):
    """The arm with a self-collision sub-link on link 0 (franka_description's ``_sc`` links): a
    ball welded to link 0 that reaches into link 1 in every configuration."""
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    _edit_urdf(
        package,
        "\n</robot>",
        """
  <link name="acme_link_0_sc"><collision><origin xyz="0 0 0.3"/><geometry><sphere radius="0.06"/></geometry></collision></link>
  <joint name="acme_link_0_sc_joint" type="fixed"><parent link="acme_link_0"/><child link="acme_link_0_sc"/></joint>
</robot>""",
    )
    return package


def test_links_that_overlap_by_design_are_named_with_the_remedy_and_filtered_by_robot_collision_filters(tmp_path):
    package = _with_overlapping_sublink(tmp_path)
    with pytest.raises(ScenarioError) as error:
        PlanningModel(load_scenario(scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1]))).check_start()
    assert "add [acme_link_0_sc, acme_link_1] to robot.collision_filters" in str(
        error.value
    ) or "add [acme_link_1, acme_link_0_sc] to robot.collision_filters" in str(error.value)
    filters = "  collision_filters: [[acme_link_0_sc, acme_link_1]]\n"
    scenario = load_scenario(scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1], robot_extra=filters, name="filtered.yaml"))
    model = PlanningModel(scenario)
    model.check_start()  # no error
    assert model.robot_contacts() == []
    make_control_plant(scenario)


@pytest.mark.parametrize(
    "filters, message",
    [
        ("[[acme_link_0_sc, acme_nowhere]]", "robot.collision_filters[0]': no link 'acme_nowhere'"),
        ("[[acme_link_0_sc]]", "robot.collision_filters[0]' must name two links"),
    ],
)
def test_a_collision_filter_naming_no_link_of_the_model_is_a_one_line_error(tmp_path, filters, message):
    package = _with_overlapping_sublink(tmp_path)
    scenario = load_scenario(scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1], robot_extra=f"  collision_filters: {filters}\n"))
    with pytest.raises(ScenarioError) as error:
        make_control_plant(scenario)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_an_arm_with_continuous_joints_builds_its_planner_and_connects_with_finite_configurations(tmp_path):
    package = vendor_arm(tmp_path, [0.2, 0.3, 0.3, 0.2])
    for i in (0, 2):  # continuous joints: no lower or upper limit
        _make_continuous(package, i)
    joints = [f"acme_joint_{i}" for i in range(4)]
    scenario = load_scenario(scenario_file(tmp_path, package, joints, [0.0, 0.4, 0.3, 0.5], robot_extra="  shoulder_joint: acme_joint_1\n"))
    connector = PlanningSubsystem(scenario).connector  # the shoulder's grid spans the continuous joint's turn
    X_start = connector.end_effector_pose()
    goal = RigidTransform(X_start.rotation(), X_start.translation() + [0.0, 0.0, -0.02])
    result = connector.connect(X_start, goal, connector.arm())
    assert np.isfinite(np.asarray(result.positions)).all() and len(result.positions) > 0


def _fk_pose(tmp_path, package, q):
    model = PlanningModel(load_scenario(scenario_file(tmp_path, package, JOINTS, q, name="fk.yaml")))
    X = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)
    return [float(v) for v in X.translation()], [float(v) for v in RollPitchYaw(X.rotation()).vector() * 180 / np.pi]


def test_the_model_command_holds_a_start_pose_solved_clear_of_a_table_its_joint_centres_hit(tmp_path, capsys):
    import json

    from sct_drake.cli import main

    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3], axes=["0 0 1", "0 1 0", "0 1 0"])
    xyz, rpy = _fk_pose(tmp_path, package, [0.0, 1.2, 0.3])
    table = (
        "objects:\n  - id: table\n    object_class: table\n    model: package://sct_drake_models/objects/table.sdf\n"
        "    pose: {xyz: [0.2, 0.0, 0.55], rpy_deg: [0, 0, 0]}\n    fixed: true\n"
    )
    path = scenario_file(tmp_path, package, JOINTS, [0.0, 0.0, 0.0], name="table.yaml")
    text = open(path).read().replace("  start_configuration: [0.0, 0.0, 0.0]\n", f"  start_pose: {{xyz: {xyz}, rpy_deg: {rpy}}}\n")
    (tmp_path / "table.yaml").write_text(text + table)
    straight = scenario_file(tmp_path, package, JOINTS, [0.0, 0.0, 0.0], name="straight.yaml")
    (tmp_path / "straight.yaml").write_text(open(straight).read() + table)
    with pytest.raises(ScenarioError, match="starts in collision"):  # the upright arm (the joints' centres) hits the table top
        PlanningModel(load_scenario(str(tmp_path / "straight.yaml"))).check_start()
    assert main(["model", str(tmp_path / "table.yaml"), "--duration", "0.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["robot_dofs"] == 3


def test_a_start_pose_is_solved_for_a_hand_whose_parts_sit_closer_than_the_ik_clearance(tmp_path):
    from sct_drake.planning.ik import MINIMUM_CLEARANCE_M, resolve_start_pose

    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3], axes=["0 0 1", "0 1 0", "0 1 0"])
    # A one-finger hand on the flange: its pad 2 mm from the palm whatever the arm does.
    _edit_urdf(
        package,
        "\n</robot>",
        """
  <link name="acme_palm"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 0.01"/><geometry><box size="0.06 0.06 0.02"/></geometry></collision></link>
  <joint name="acme_palm_joint" type="fixed"><parent link="acme_flange"/><child link="acme_palm"/></joint>
  <link name="acme_finger"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="acme_pad"><collision><origin xyz="0.025 0 0.02"/><geometry><box size="0.01 0.02 0.04"/></geometry></collision></link>
  <joint name="acme_pad_joint" type="fixed"><parent link="acme_finger"/><child link="acme_pad"/></joint>
  <joint name="acme_finger_joint" type="prismatic"><parent link="acme_palm"/><child link="acme_finger"/><origin xyz="0 0 0.022"/>
    <axis xyz="-1 0 0"/><limit lower="0" upper="0.03" effort="20" velocity="0.1"/></joint>
</robot>""",
    )
    xyz, rpy = _fk_pose(tmp_path, package, [0.3, 0.8, 0.6])
    hand = "  hand_joints: [acme_finger_joint]\n  hand_open: [0.0]\n  hand_closed: [0.03]\n  hand_squeeze: [10.0]\n"
    path = scenario_file(tmp_path, package, JOINTS, [0.0, 0.0, 0.0], name="hand.yaml")
    text = open(path).read().replace("  start_configuration: [0.0, 0.0, 0.0]\n", f"  start_pose: {{xyz: {xyz}, rpy_deg: {rpy}}}\n")
    for name in ("hand_joints", "hand_open", "hand_closed", "hand_squeeze"):
        text = text.replace(f"  {name}: []\n", "")
    (tmp_path / "hand.yaml").write_text(text.replace("  end_effector_frame: acme_flange\n", "  end_effector_frame: acme_flange\n" + hand))
    scenario = load_scenario(str(tmp_path / "hand.yaml"))
    model = PlanningModel(scenario)
    near = model.robot_near_misses(MINIMUM_CLEARANCE_M)
    assert near and not model.robot_contacts()  # the pad is near the palm, not in it
    resolved = resolve_start_pose(scenario)
    assert len(resolved.robot.start_configuration) == 3


def test_a_point_distance_that_drake_cannot_compute_on_a_mesh_leaves_the_aperture_unknown():
    from sct_drake.planning import grasp

    class Query:
        def ComputeSignedDistanceToPoint(self, p, threshold):
            raise RuntimeError("DistanceToPoint from meshes: FeatureNormalSet: Cannot compute a vertex normal")

    class Source:
        def query_object(self):
            return Query()

    assert grasp._distances_to_point(None, np.zeros(3), {1}, Source()) == {}


def test_the_model_command_gives_a_continuous_joint_null_limits_in_valid_json_and_says_continuous(tmp_path, capsys):
    import json

    from sct_drake.cli import main

    package = vendor_arm(tmp_path, [0.2, 0.3, 0.3, 0.2])
    _make_continuous(package, 0)
    joints = [f"acme_joint_{i}" for i in range(4)]
    path = scenario_file(tmp_path, package, joints, [0.0, 0.4, 0.3, 0.5], robot_extra="  shoulder_joint: acme_joint_1\n")
    assert main(["model", str(path), "--duration", "0.1", "--json"]) == 0

    def refuse(constant):
        raise AssertionError(f"not JSON: {constant}")

    arm = json.loads(capsys.readouterr().out, parse_constant=refuse)["arm_joints"]
    assert arm[0]["lower_rad"] is None and arm[0]["upper_rad"] is None and arm[1]["lower_rad"] is not None
    assert main(["model", str(path), "--duration", "0.1"]) == 0
    assert "continuous" in capsys.readouterr().out.splitlines()[2]


def _with_two_phalanx_finger(tmp_path, *, distal_transmission=True):
    """The arm with a one-finger hand of two phalanges, as a ROS description ships a gripper whose
    distal joints have a transmission each (Gazebo's controllers drive them) and the flange frame."""
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3], axes=["0 0 1", "0 1 0", "0 1 0"])
    inertial = '<inertial><origin xyz="0.02 0 0"/><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>'
    phalanx = '<collision><origin xyz="0.02 0 0"/><geometry><box size="0.04 0.01 0.01"/></geometry></collision>'
    transmissions = _transmission("proximal_trans", "acme_proximal_joint", "EffortJointInterface")
    if distal_transmission:
        transmissions += _transmission("distal_trans", "acme_distal_joint", "EffortJointInterface")
    _edit_urdf(
        package,
        "\n</robot>",
        f"""
  <link name="acme_proximal">{inertial}{phalanx}</link>
  <joint name="acme_proximal_joint" type="revolute"><parent link="acme_flange"/><child link="acme_proximal"/><origin xyz="0.03 0 0.02"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="2" velocity="1"/></joint>
  <link name="acme_distal">{inertial}{phalanx}</link>
  <joint name="acme_distal_joint" type="revolute"><parent link="acme_proximal"/><child link="acme_distal"/><origin xyz="0.04 0 0"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="2" effort="2" velocity="1"/></joint>
  {transmissions}
</robot>""",
    )
    hand = "  hand_joints: [acme_proximal_joint]\n  hand_open: [0.0]\n  hand_closed: [1.2]\n  hand_squeeze: [1.0]\n"
    text = Path(scenario_file(tmp_path, package, JOINTS, [0.0, 0.3, 0.3])).read_text()
    for name in ("hand_joints", "hand_open", "hand_closed", "hand_squeeze"):
        text = text.replace(f"  {name}: []\n", "")
    (tmp_path / "finger.yaml").write_text(text.replace("  end_effector_frame: acme_flange\n", "  end_effector_frame: acme_flange\n" + hand))
    return str(tmp_path / "finger.yaml")


@pytest.mark.parametrize("distal_transmission", [True, False])
def test_a_joint_with_a_transmission_that_the_scenario_does_not_command_is_passive_and_its_body_is_the_hands(tmp_path, distal_transmission):
    from sct_drake.systems.actuation import RobotActuation

    scenario = load_scenario(_with_two_phalanx_finger(tmp_path, distal_transmission=distal_transmission))
    control = make_control_plant(scenario)
    plant = control.plant
    assert plant.num_actuators() == 4  # the three arm joints and the commanded finger; the distal joint has none
    assert [joint.name() for joint in control.passive_joints] == ["acme_distal_joint"]
    RobotActuation(control)  # had raised KeyError on the distal joint's actuator
    distal = plant.GetBodyByName("acme_distal").index()
    assert distal in control.hand_bodies  # the distal phalanx is the hand's (expected contacts, grasp force, aperture)
    assert plant.GetBodyByName("acme_link_2").index() not in control.hand_bodies


def test_the_model_command_lists_the_passive_joints(tmp_path, capsys):
    import json

    from sct_drake.cli import main

    path = _with_two_phalanx_finger(tmp_path)
    assert main(["model", path, "--duration", "0.05", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["passive_joints"] == ["acme_distal_joint"]
    assert main(["model", path, "--duration", "0.05"]) == 0
    assert "passive joints (in neither robot.arm_joints nor robot.hand_joints: no torque): acme_distal_joint" in capsys.readouterr().out


def _commanding_the_distal_joint(path, extra: str = "") -> str:
    text = Path(path).read_text().replace("hand_joints: [acme_proximal_joint]", "hand_joints: [acme_proximal_joint, acme_distal_joint]")
    text = text.replace("hand_open: [0.0]", "hand_open: [0.0, 0.0]").replace("hand_squeeze: [1.0]", "hand_squeeze: [1.0, 0.5]")
    Path(path).write_text(text.replace("hand_closed: [1.2]", "hand_closed: [1.2, 0.0]") + extra)
    return path


def test_a_hand_joint_held_still_settles_by_the_hands_travel(tmp_path):
    from sct_drake.control.gains import finger_gains_for

    control = make_control_plant(load_scenario(_commanding_the_distal_joint(_with_two_phalanx_finger(tmp_path))))
    gains = finger_gains_for(control)
    # The distal joint is held at 0 (open == closed): its settle speed and target band are the
    # proximal joint's, not a zero span's 4e-11 rad/s (the hand never reported closed).
    assert gains.settled_speed[1] == gains.settled_speed[0] > 0.01 and gains.at_target[1] == gains.at_target[0]


def test_robot_rotor_inertia_sets_the_reflected_inertia_of_commanded_joints_and_names_a_bad_one(tmp_path):
    path = _with_two_phalanx_finger(tmp_path)
    bare = make_control_plant(load_scenario(path))
    M_bare = np.diag(bare.plant.CalcMassMatrix(bare.plant.CreateDefaultContext()))
    robot = "robot:\n"
    text = Path(path).read_text().replace(robot, robot + "  rotor_inertia: {acme_joint_2: 0.1, acme_proximal_joint: 0.002}\n", 1)
    Path(path).write_text(text)
    control = make_control_plant(load_scenario(path))
    M = np.diag(control.plant.CalcMassMatrix(control.plant.CreateDefaultContext()))
    for name, inertia in (("acme_joint_2", 0.1), ("acme_proximal_joint", 0.002)):
        i = control.plant.GetJointByName(name).velocity_start()
        assert M[i] == pytest.approx(M_bare[i] + inertia, abs=1e-12)
    for entry, message in (
        ("acme_nowhere: 0.1", "'robot.rotor_inertia.acme_nowhere': no joint 'acme_nowhere'"),
        ("acme_distal_joint: 0.1", "joint 'acme_distal_joint' is not commanded (list it in robot.arm_joints or robot.hand_joints)"),
        ("acme_joint_2: -1.0", "'robot.rotor_inertia.acme_joint_2' must be a finite inertia >= 0"),
    ):
        Path(path).write_text(text.replace("acme_joint_2: 0.1, acme_proximal_joint: 0.002", entry))
        with pytest.raises(ScenarioError) as error:
            make_control_plant(load_scenario(path))
        assert message in str(error.value) and "\n" not in str(error.value)


def test_a_transmission_gear_reduction_is_dropped_in_the_cached_copy_without_drakes_warning_per_parse(tmp_path, caplog):
    import logging

    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    _edit_urdf(
        package,
        "\n</robot>",
        _transmission("t0", "acme_joint_0", "EffortJointInterface").replace(
            "<mechanicalReduction>1</mechanicalReduction>", "<mechanicalReduction>160</mechanicalReduction>"
        )
        + "\n</robot>",
    )
    with caplog.at_level(logging.WARNING):
        control = make_control_plant(load_scenario(scenario_file(tmp_path, package, JOINTS, [0.0, 0.1, 0.1])))
    assert control.plant.num_actuators() == 3
    assert "mechanicalReduction" not in caplog.text
    assert "<mechanicalReduction>160" in (package / "urdf" / "acme.urdf").read_text()  # the vendor's file is untouched
