"""``sct-drake setup``: a vendor's model read into a robot block. On the shipped arms the derived
block names what the hand-written one names; on small vendor-style models of the tests' own (a
one-jaw gripper, a mimic pair, fixed fingers, a 5-DOF arm, a finger without collision geometry)
it derives what it can and says what it cannot, never with a traceback."""

import json

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from urdf_parts import gripper_arm

from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.robot_setup import derive_robot
from sct_drake.scene.scenario import load_scenario


@pytest.mark.parametrize("scenario_name", ["mug_table", "mug_table_jaco2"])
def test_on_a_shipped_arm_the_derived_block_names_the_hand_written_ones_joints_and_its_tool_centre_point(scenario_name):
    scenario = load_scenario(scenario_name)
    derived = derive_robot(scenario.robot.model).block
    assert derived["arm_joints"] == scenario.robot.arm_joints and derived["hand_joints"] == scenario.robot.hand_joints
    # open and closed on the same sides as the hand-written block
    assert np.all(
        np.sign(np.subtract(derived["hand_closed"], derived["hand_open"]))
        == np.sign(np.subtract(scenario.robot.hand_closed, scenario.robot.hand_open))
    )
    # the TCP: the same axes (the templates' convention), within 1 cm of the hand-chosen point
    control = make_control_plant(scenario)
    plant, context = control.plant, control.plant.CreateDefaultContext()
    X_link_tcp = plant.GetFrameByName(derived["end_effector_frame"]).CalcPose(context, control.end_effector_frame).inverse()
    offset = derived["end_effector_offset"]
    R = RollPitchYaw(np.radians(offset["rpy_deg"])).ToRotationMatrix().matrix()
    np.testing.assert_allclose(R, X_link_tcp.rotation().matrix(), atol=1e-6)
    assert np.linalg.norm(np.array(offset["xyz"]) - X_link_tcp.translation()) < 0.01
    # the thumb presses as hard as the two fingers facing it
    squeeze = derived["hand_squeeze"]
    assert squeeze[0] == pytest.approx(squeeze[1] + squeeze[2])


def test_a_two_finger_gripper_gets_its_tcp_between_the_fingers_with_x_along_their_closing(tmp_path):
    derived = derive_robot(str(gripper_arm(tmp_path)))
    block = derived.block
    assert block["arm_joints"] == [f"joint_{k}" for k in range(1, 7)] and block["hand_joints"] == ["finger_left_joint", "finger_right_joint"]
    assert block["hand_open"] == [0.0, 0.0] and block["hand_closed"] == [0.04, 0.04]
    assert block["end_effector_frame"] == "link_6" and abs(block["end_effector_offset"]["xyz"][0]) < 1e-6
    R = RollPitchYaw(np.radians(block["end_effector_offset"]["rpy_deg"])).ToRotationMatrix().matrix()
    assert abs(R[:, 0] @ [1, 0, 0]) == pytest.approx(1.0) and R[:, 2] @ [0, 0, 1] == pytest.approx(1.0)
    assert derived.diagnostics == []


def test_a_mimic_follower_is_folded_into_its_leader(tmp_path):
    block = derive_robot(str(gripper_arm(tmp_path, gripper="mimic"))).block
    assert block["hand_joints"] == ["finger_left_joint"]


def test_a_one_jaw_gripper_gets_its_tcp_where_the_jaws_meet_not_at_the_flange(tmp_path):
    block = derive_robot(str(gripper_arm(tmp_path, gripper="one"))).block
    assert block["hand_joints"] == ["jaw_joint"] and block["arm_joints"][-1] == "joint_6"
    x, _, z = block["end_effector_offset"]["xyz"]
    assert z > 0.25  # out at the jaws, beyond the palm (0.2 out on link_6)
    # midway between the fixed jaw (x = -0.05) and the moving one at half-open (x = 0.05 - 0.04)
    assert x == pytest.approx(-0.02, abs=0.005)


def test_fixed_fingers_are_a_rigid_gripper_reported_not_a_crash(tmp_path):
    derived = derive_robot(str(gripper_arm(tmp_path, gripper="fixed")))
    assert derived.block["hand_joints"] == []
    assert any("fixed in the model: a rigid gripper" in line for line in derived.diagnostics)


def test_a_five_joint_arm_and_a_finger_without_collision_geometry_are_said_with_their_remedy(tmp_path):
    derived = derive_robot(str(gripper_arm(tmp_path, arm_joints=5, finger_collision=False)))
    assert len(derived.block["arm_joints"]) == 5
    assert any("the arm has 5 joints" in line and "not 'singularity'" not in line for line in derived.diagnostics)
    assert any("fingers without collision geometry: finger_left_joint, finger_right_joint" in line for line in derived.diagnostics)


def test_a_bare_frame_beyond_a_fingertip_and_a_shapeless_linkage_bar_leave_the_tcp_where_the_pads_are(tmp_path):
    plain = derive_robot(str(gripper_arm(tmp_path, gripper="mimic", name="plain")))
    framed = derive_robot(str(gripper_arm(tmp_path, gripper="mimic", name="framed", bare_frames=True)))
    assert framed.block["end_effector_offset"] == plain.block["end_effector_offset"]
    assert framed.block["hand_joints"] == ["finger_left_joint"]
    assert not any(line.startswith("fingers without collision geometry") for line in framed.diagnostics)
    assert any("followers without collision geometry: linkage_joint" in line for line in framed.diagnostics)


@pytest.mark.slow
def test_setup_writes_a_scenario_that_loads_and_whose_task_is_feasible_from_its_start(tmp_path, capsys):
    from sct_drake.cli import main

    out = tmp_path / "jaco2_shelf.yaml"
    assert main(["setup", "package://sct_drake_models/jaco2/jaco2.urdf", "--scene", "container_shelf_jaco2", "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["checked"]["loads"] and result["checked"]["task"].startswith("feasible")
    assert main(["simulate", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] and report["reason"] is None


def test_setup_refuses_a_bad_packages_item_and_a_missing_model_in_one_line(tmp_path, capsys):
    from sct_drake.cli import main

    assert main(["setup", str(tmp_path / "none.urdf"), "--out", str(tmp_path / "o.yaml")]) == 2
    assert "model file not found" in capsys.readouterr().err
    assert main(["setup", str(gripper_arm(tmp_path)), "--packages", "nodir", "--out", str(tmp_path / "o.yaml")]) == 2
    assert "--packages nodir: expected NAME=DIR" in capsys.readouterr().err


def test_a_material_defined_again_with_another_colour_gets_a_name_of_its_own_and_the_same_colour_keeps_its_name():
    import xml.etree.ElementTree as ElementTree

    from sct_drake.scene.vendor_urdf import normalize

    def visual(colour):
        return f'<visual><geometry><box size="1 1 1"/></geometry><material name="carbon"><color rgba="{colour}"/></material></visual>'

    links = [("a", "0.3 0.3 0.3 1"), ("b", "0.3 0.3 0.3 1"), ("c", "0.8 0.8 0.9 1"), ("d", "0.8 0.8 0.9 1")]
    root = ElementTree.fromstring('<robot name="r">' + "".join(f'<link name="{n}">{visual(c)}</link>' for n, c in links) + "</robot>")
    changed = normalize(root)  # Drake refuses the file as written: "Material 'carbon' was previously defined"
    names = [link.find("visual/material").get("name") for link in root.iter("link")]
    assert names[0] == names[1] == "carbon" and names[2] != "carbon" and names[3] != "carbon"
    assert any("renamed 2 <material>" in line for line in changed)


def test_a_wrist_joint_whose_child_link_is_named_gripper_stays_in_the_arm(tmp_path):
    path = gripper_arm(tmp_path)
    path.write_text(path.read_text().replace('name="link_6"', 'name="gripper_base"').replace('link="link_6"', 'link="gripper_base"'))
    block = derive_robot(str(path)).block
    assert block["arm_joints"][-1] == "joint_6" and block["hand_joints"] == ["finger_left_joint", "finger_right_joint"]


@pytest.mark.parametrize("scenario_name", ["mug_table", "mug_table_jaco2"])
def test_the_grasp_self_test_holds_the_mug_and_the_bottle_in_the_shipped_hands(scenario_name):
    from sct_drake.apps.setup_check import grasp_self_test

    for object_class in ("mug", "container"):
        result = grasp_self_test(load_scenario(scenario_name), object_class)
        assert result["held"] and result["slip_m"] < 0.005, result
        assert result["overlap"] is None  # the object fits the open hand at the TCP


def test_the_grasp_self_test_says_where_an_object_at_a_tcp_too_near_the_palm_lies_inside_the_hand():
    import dataclasses

    from sct_drake.apps.setup_check import grasp_self_test, readiness
    from sct_drake.geometry.poses import Pose
    from sct_drake.scene.scenario import replace

    scenario = load_scenario("mug_table")
    offset = scenario.robot.end_effector_offset
    # The TCP 6 cm back along its approach axis (z), into the palm.
    back = Pose(xyz=list(np.asarray(offset.xyz) - offset.to_rigid_transform().rotation().col(2) * 0.06), rpy_deg=list(offset.rpy_deg))
    deep = replace(scenario, robot=dataclasses.replace(scenario.robot, end_effector_offset=back))
    result = grasp_self_test(deep, "container")
    assert result["overlap"] is not None and result["overlap"]["depth_mm"] > 1.0 and result["overlap"]["link"].startswith("edan_")
    row = dict((check, found) for check, _, found in readiness(deep))["grasp: container"]
    assert f"lies {result['overlap']['depth_mm']:.1f} mm inside {result['overlap']['link']}: the TCP is too near the hand" in row


@pytest.mark.parametrize("rpy_deg", [[0, 0, 90], [90, 0, 0]])
def test_the_grasp_self_test_catches_a_wrongly_oriented_tool_centre_point(rpy_deg):
    import dataclasses

    from sct_drake.apps.setup_check import grasp_self_test
    from sct_drake.geometry.poses import Pose
    from sct_drake.scene.scenario import replace

    scenario = load_scenario("mug_table")
    turned = replace(scenario, robot=dataclasses.replace(scenario.robot, end_effector_offset=Pose(xyz=[0, 0, 0], rpy_deg=rpy_deg)))
    assert not grasp_self_test(turned, "container")["held"]


def test_setup_check_prints_the_readiness_table_and_exits_0_when_ready_1_when_not(tmp_path, capsys):
    from sct_drake.cli import main

    assert main(["setup", "--check", "mug_table"]) == 0
    out = capsys.readouterr().out
    assert "grasp: container" in out and out.strip().endswith("ready")
    wrong = tmp_path / "turned.yaml"
    wrong.write_text(
        open(load_scenario("mug_table").source)
        .read()
        .replace("  end_effector_frame: edan_tcp\n", "  end_effector_frame: edan_tcp\n  end_effector_offset: {xyz: [0, 0, 0], rpy_deg: [0, 0, 90]}\n")
    )
    assert main(["setup", "--check", str(wrong), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert not result["ready"] and any(row["check"] == "grasp: container" and not row["ok"] for row in result["readiness"])
    assert main(["setup", "--check", "mug_table", "--out", str(tmp_path / "x.yaml")]) == 2


def _gripper_scenario(tmp_path, hand_block: str):
    from sct_drake.scene.scenario import load_scenario_from_string

    model = gripper_arm(tmp_path, gripper="mimic")
    text = (
        f"robot:\n  model: {model}\n  base_frame: base_link\n  mount_frame: world\n"
        "  arm_joints: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]\n  end_effector_frame: link_6\n"
        f"{hand_block}  start_configuration: [0, 0.3, 0.3, 0, 0.3, 0]\nvirtual_walls: false\n"
    )
    return load_scenario_from_string(text, source=str(tmp_path / "gripper.yaml"))


def test_both_fingers_of_a_mimic_pair_listed_as_a_vendors_users_write_them_fold_into_the_leader(tmp_path):
    both = "  hand_joints: [finger_left_joint, finger_right_joint]\n  hand_open: [0.0, 0.0]\n  hand_closed: [0.04, 0.04]\n  hand_squeeze: [5, 5]\n"
    scenario = _gripper_scenario(tmp_path, both)
    assert scenario.robot.hand_joints == ["finger_left_joint"] and scenario.robot.hand_closed == [0.04]
    only_follower = "  hand_joints: [finger_right_joint]\n  hand_open: [0.0]\n  hand_closed: [0.04]\n  hand_squeeze: [5]\n"
    assert _gripper_scenario(tmp_path, only_follower).robot.hand_joints == ["finger_left_joint"]


def test_a_listed_follower_whose_values_do_not_follow_its_leader_is_refused_naming_the_field(tmp_path):
    from sct_drake.scene.scenario import ScenarioError

    inconsistent = (
        "  hand_joints: [finger_left_joint, finger_right_joint]\n  hand_open: [0.0, 0.0]\n  hand_closed: [0.04, 0.02]\n  hand_squeeze: [5, 5]\n"
    )
    with pytest.raises(
        ScenarioError, match=r"field 'robot.hand_closed\[1\]': joint 'finger_right_joint' mimics 'finger_left_joint'.*so it is 0.04, not 0.02"
    ):
        _gripper_scenario(tmp_path, inconsistent)


def test_a_model_without_moving_joints_is_said_not_to_be_an_arm(tmp_path):
    path = tmp_path / "rock.urdf"
    path.write_text('<robot name="rock"><link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link></robot>')
    derived = derive_robot(str(path))
    assert derived.block["arm_joints"] == [] and any(line.startswith("no arm joint") for line in derived.diagnostics)


def test_a_parallel_jaw_built_of_a_mount_and_a_rubber_pad_gets_its_tcp_at_the_pads_not_the_mean_of_its_boxes(tmp_path):
    # Each finger as the Panda's: a wide screw mount at its root (set back from the object) and a
    # rubber pad at its tip whose face meets the object; the pads span 0.06-0.08 along the approach.
    path = gripper_arm(tmp_path)
    text = path.read_text()
    for side, sign in (("left", 1), ("right", -1)):
        old = f'<link name="finger_{side}">'
        start = text.index(old)
        end = text.index("</link>", start) + len("</link>")
        mount = '<collision><origin xyz="{x} 0 0.01"/><geometry><box size="0.02 0.04 0.02"/></geometry></collision>'.format(x=0.01 * sign)
        pad = '<collision><origin xyz="0 0 0.07"/><geometry><box size="0.01 0.02 0.02"/></geometry></collision>'
        inertial = '<inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>'
        text = text[:start] + f'<link name="finger_{side}">{inertial}{mount}{pad}</link>' + text[end:]
    path.write_text(text)
    block = derive_robot(str(path)).block
    # link_6's frame is 0.2 below the palm's; the fingers' frames 0.04 above it: the pads' distal
    # halves are centred 0.2 + 0.04 + 0.075 out (the mean of all boxes would be 0.2 + 0.04 + 0.045).
    assert block["end_effector_offset"]["xyz"][2] == pytest.approx(0.315, abs=0.002)
    assert block["hand_speed"] == [1.0, 1.0]  # the fingers' velocity limits in the model


def test_the_grasp_self_test_says_an_object_wider_than_the_open_hand_does_not_fit(tmp_path):
    import dataclasses

    from sct_drake.apps.setup_check import grasp_self_test

    scenario = load_scenario("mug_table_jaco2")
    narrow = dataclasses.replace(scenario, robot=dataclasses.replace(scenario.robot, hand_aperture_m=0.05))
    result = grasp_self_test(narrow, "mug")
    assert result["fits"] is False and not result["held"] and "50.00 mm" in result["reason"]


def test_a_five_joint_arms_task_is_refused_as_too_few_joints_not_as_a_singularity(tmp_path):
    from sct_drake.planning import PlanningSubsystem
    from sct_drake.scene.scenario import load_scenario_from_string

    path = gripper_arm(tmp_path, arm_joints=5)
    block = derive_robot(str(path)).block
    robot = "\n".join(f"  {key}: {json.dumps(value)}" for key, value in block.items())
    scene = open(load_scenario("mug_table").source).read()
    start, end = scene.index("robot:"), scene.index("\nwheelchair_model:")
    text = scene[:start] + "robot:\n" + robot + '\n  mount_frame: "wheelchair::arm_mount"' + scene[end:]
    text = text.replace('  mount_frame: "world"\n', "", 1)
    planner = PlanningSubsystem(load_scenario_from_string(text, source=str(tmp_path / "five.yaml")), reachability=False)
    reason = planner.plan_from_start().reason
    assert reason.kind == "too_few_joints" and "5 joints" in reason.detail


def _l_shaped_obj(path):
    """A closed L-shaped prism (a housing and a plate, as a one-jaw gripper's fixed jaw): its
    convex hull is some 1.6 times its volume."""
    outline = [(0.0, 0.0), (0.1, 0.0), (0.1, 0.02), (0.02, 0.02), (0.02, 0.06), (0.0, 0.06)]
    vertices = [(x - 0.03, y, z) for y in (-0.015, 0.015) for x, z in outline]
    faces = []
    for k in range(1, 5):  # both L faces: a fan from the corner, which sees every vertex
        faces += [(0, k + 1, k), (6, 6 + k, 6 + k + 1)]
    for k in range(6):  # the sides
        a, b = k, (k + 1) % 6
        faces += [(a, b, 6 + b), (a, 6 + b, 6 + a)]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    return path


def test_a_jaw_whose_collision_mesh_is_concave_is_said_with_the_remedy_and_a_box_is_not(tmp_path):
    path = gripper_arm(tmp_path, gripper="one")
    assert not any("concave" in line for line in derive_robot(str(path)).diagnostics)
    mesh = _l_shaped_obj(tmp_path / "jaw.obj")
    text = path.read_text()
    start = text.index('<link name="jaw_fixed">')
    end = text.index("</link>", start)
    link = text[start:end]
    collision = link[link.index("<collision>") : link.index("</collision>") + len("</collision>")]
    text = text[:start] + link.replace(collision, f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>') + text[end:]
    path.write_text(text)
    concave = [line for line in derive_robot(str(path)).diagnostics if "concave" in line]
    assert len(concave) == 1 and "jaw_fixed" in concave[0] and "convex decomposition" in concave[0]
    ratio = float(concave[0].split("its convex hull ")[1].split("x")[0])
    assert 1.4 < ratio < 1.8
