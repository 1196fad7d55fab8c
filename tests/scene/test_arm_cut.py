"""One arm taken out of a whole robot (``sct-drake setup --arm JOINT``): the model is cut at the
link the joint hangs from, the arm mounted at its shoulder resting on the mount, and a gripper's
``<mimic>`` followers sampled where their leader puts them."""

import numpy as np
import pytest
from pydrake.geometry import SceneGraph  # noqa: F401  (the plant's geometry below)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from urdf_parts import INERTIA, joint, link

from sct_drake.scene.arm_cut import shoulder_mount_offset
from sct_drake.scene.robot_setup import derive_robot
from sct_drake.scene.scenario import ScenarioError


def two_armed(tmp_path, *, shoulder_below=0.0):
    """A torso with a head and two 6-joint arms, each with a two-finger gripper whose second
    finger ``<mimic>``s the first and overlaps it by design wherever it follows it.
    ``shoulder_below``: how far each arm's first link reaches below its joint (m)."""
    links, joints = [link("torso", (0.3, 0.3, 0.6), z=0.3), link("head", (0.1, 0.1, 0.1), z=0.05)], []
    joints.append(joint("head_joint", "torso", "head", xyz=(0, 0, 0.65), axis=(0, 0, 1)))
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    for side, y in (("l", 0.25), ("r", -0.25)):
        parent = "torso"
        for k in range(6):
            child = f"{side}_link_{k + 1}"
            first = k == 0
            links.append(link(child, (0.05, 0.05, 0.2 + shoulder_below * first), z=0.1 - shoulder_below / 2 * first))
            joints.append(joint(f"{side}_joint_{k + 1}", parent, child, axis=axes[k], xyz=(0, y, 0.5) if first else (0, 0, 0.2)))
            parent = child
        links.append(link(f"{side}_palm", (0.12, 0.06, 0.04), z=0.02))
        joints.append(joint(f"{side}_palm_mount", parent, f"{side}_palm", kind="fixed"))
        for finger, dy, mimic in (("a", 0.0, None), ("b", 0.02, f"{side}_finger_a_joint")):
            links.append(link(f"{side}_finger_{finger}", (0.02, 0.03, 0.08), z=0.04))
            joints.append(
                joint(
                    f"{side}_finger_{finger}_joint",
                    f"{side}_palm",
                    f"{side}_finger_{finger}",
                    kind="prismatic",
                    xyz=(0.05, dy, 0.04),
                    axis=(-1, 0, 0),
                    lower=0.0,
                    upper=0.04,
                    mimic=mimic,
                )
            )
    path = tmp_path / "two_armed.urdf"
    path.write_text('<?xml version="1.0"?><robot name="two_armed">' + "".join(links) + "".join(joints) + "</robot>")
    return path


def test_the_named_arm_alone_is_derived_from_a_whole_robot_mounted_on_the_link_it_hangs_from(tmp_path):
    derived = derive_robot(str(two_armed(tmp_path)), arm="r_joint_1")
    block = derived.block
    assert block["base_frame"] == "torso"
    assert block["arm_joints"] == [f"r_joint_{k}" for k in range(1, 7)]
    assert block["hand_joints"] == ["r_finger_a_joint"]  # its follower folded in; the left arm and the head cut away
    np.testing.assert_allclose(derived.shoulder_in_base, [0.0, -0.25, 0.5], atol=1e-9)


def test_a_whole_robot_without_arm_says_to_name_one(tmp_path):
    derived = derive_robot(str(two_armed(tmp_path)))
    assert derived.shoulder_in_base is None
    assert any("--arm" in line for line in derived.diagnostics)


def test_an_arm_joint_the_model_lacks_is_one_line_naming_it(tmp_path):
    with pytest.raises(ScenarioError, match="no joint 'r_joint_9'"):
        derive_robot(str(two_armed(tmp_path)), arm="r_joint_9")


def test_the_cut_arm_rests_on_the_mount_its_first_link_lowered_below_its_joint_lifts_it(tmp_path):
    derived = derive_robot(str(two_armed(tmp_path, shoulder_below=0.08)), arm="l_joint_1")
    np.testing.assert_allclose(derived.shoulder_in_base, [0.0, 0.25, 0.5 - 0.08], atol=1e-6)


def test_the_shoulder_offset_takes_the_lowest_point_over_the_first_joints_range():
    from pydrake.multibody.parsing import Parser

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    # A first link 0.3 long along its x, turning about the base's x: it reaches 0.3 below its joint at +-90 degrees.
    urdf = (
        f'<robot name="r"><link name="base"/><link name="upper">{INERTIA}<collision><origin xyz="0.0 0.15 0"/><geometry><box size="0.02 0.3 0.02"/></geometry></collision></link>'
        + joint("shoulder", "base", "upper", xyz=(0, 0, 0.4), axis=(1, 0, 0), lower=-1.5707963, upper=1.5707963)
        + "</robot>"
    )
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    offset = shoulder_mount_offset(
        plant, plant_context, scene_graph.model_inspector(), plant.GetFrameByName("base"), plant.GetJointByName("shoulder")
    )
    np.testing.assert_allclose(offset, [0.0, 0.0, 0.4 - 0.3], atol=1e-6)  # the far end of the box, turned straight down
    assert plant.GetJointByName("shoulder").get_angle(plant_context) == 0.0  # the context as it was


def test_a_mimic_follower_overlapping_its_leader_by_design_is_filtered_where_it_follows_it(tmp_path):
    block = derive_robot(str(two_armed(tmp_path)), arm="r_joint_1").block
    assert ["r_finger_a", "r_finger_b"] in block["collision_filters"]  # sampled apart, they overlap in about 3 of 4 samples only


def test_a_joint_named_as_a_grippers_that_carries_the_fingers_is_the_wrist_not_a_finger(tmp_path):
    # Alex's SAKE hand: the arm's last joint is 'RightGripperYaw', the two fingers hang below it.
    links, joints, parent = [link("base", (0.1, 0.1, 0.1), z=0.05)], [], "base"
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    for k, name in enumerate(["j1", "j2", "j3", "j4", "j5", "gripper_yaw"]):
        links.append(link(f"l{k}"))
        joints.append(joint(name, parent, f"l{k}", axis=axes[k]))
        parent = f"l{k}"
    for finger, x in (("a", 0.04), ("b", -0.04)):
        links.append(link(f"finger_{finger}", (0.02, 0.03, 0.08), z=0.04))
        joints.append(joint(f"gripper_{finger}_joint", parent, f"finger_{finger}", xyz=(x, 0, 0.2), axis=(0, 1, 0), lower=-1.0, upper=0.3))
    path = tmp_path / "yaw.urdf"
    path.write_text('<?xml version="1.0"?><robot name="yaw">' + "".join(links) + "".join(joints) + "</robot>")
    block = derive_robot(str(path)).block
    assert block["arm_joints"][-1] == "gripper_yaw" and len(block["arm_joints"]) == 6
    assert block["hand_joints"] == ["gripper_a_joint", "gripper_b_joint"]
