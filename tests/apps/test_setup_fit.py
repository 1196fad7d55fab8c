"""What ``sct-drake setup`` does to fit a vendor's arm and a scene together: the scene moved toward a
shorter arm (``--fit-reach``), a vendor's SRDF read as collision filters, a third slash in a
``package:///`` URI, and the readiness table's ``statics`` row for an arm its limits cannot hold."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sct_drake.apps.setup_mount import shifted_scene_text, toward_arm
from sct_drake.scene.paths import split_package_uri
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.vendor_urdf import srdf_disabled_pairs, vendor_srdf

SCENE = """# a comment kept
robot:
  model: package://sct_drake_models/x.urdf
  mount_pose: {xyz: [0.0, 0.1, 0.2], rpy_deg: [0, 0, 0]}
objects:
  - id: shelf
    pose: {xyz: [0.78, -0.40, 0.0], rpy_deg: [0, 0, 0]}
  - id: bottle
    pose: {xyz: [1.09, -0.4, 0.75], rpy_deg: [0, 0, 0]}
obstacles:
  - id: forearm
    pose: {xyz: [0.85, -0.90, 0.80], rpy_deg: [0, 0, 90]}
    waypoints:
      - {t: 11.0, xyz: [0.85, 0.20, 0.80], rpy_deg: [0, 0, 90]}
plant_config:
  time_step: 0.004
"""


def _xyz(text: str) -> list[list[float]]:
    import re

    return [[float(v) for v in m.split(",")] for m in re.findall(r"xyz: \[([^\]]*)\]", text)]


def test_the_scene_shift_moves_objects_and_obstacles_and_leaves_the_robot_and_comments():
    moved = shifted_scene_text(SCENE, np.array([-0.2, 0.05]))
    before, after = _xyz(SCENE), _xyz(moved)
    assert after[0] == before[0]  # the robot's mount_pose
    for old, new in zip(before[1:], after[1:]):
        np.testing.assert_allclose(new, [old[0] - 0.2, old[1] + 0.05, old[2]], atol=1e-9)
    assert moved.startswith("# a comment kept\n") and "time_step: 0.004" in moved


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_shifting_a_scene_there_and_back_returns_its_poses(dx, dy):
    there = shifted_scene_text(SCENE, np.array([dx, dy]))
    back = shifted_scene_text(there, np.array([-dx, -dy]))
    np.testing.assert_allclose(_xyz(back), _xyz(SCENE), atol=2e-4)  # written to 4 decimals


def test_the_scene_moves_toward_the_mount_from_its_movable_object():
    scenario = load_scenario("container_shelf")
    direction = toward_arm(scenario, np.array([0.05, -0.40, 0.52]))
    np.testing.assert_allclose(direction, [-1.0, 0.0], atol=1e-6)  # the bottle lies straight ahead of the mount


def test_a_package_uri_with_a_third_slash_names_the_same_package():
    assert split_package_uri("package:///example-robot-data/robots/a.stl") == ("example-robot-data", "robots/a.stl")
    assert split_package_uri("package://example-robot-data/robots/a.stl") == ("example-robot-data", "robots/a.stl")


SRDF = """<robot name="r">
  <disable_collisions link1="upper" link2="forearm" reason="Adjacent"/>
  <disable_collisions link1="forearm" link2="upper" reason="Never"/>
  <disable_collisions link1="forearm" link2="wrist_sensor" reason="Never"/>
  <disable_collisions link1="torso" link2="forearm" reason="Never"/>
</robot>"""


def test_the_pairs_a_vendors_srdf_disables_are_read_once_each_among_the_models_links(tmp_path):
    path = tmp_path / "r.srdf"
    path.write_text(SRDF)
    assert srdf_disabled_pairs(path, ["upper", "forearm", "wrist_sensor"]) == [["forearm", "upper"], ["forearm", "wrist_sensor"]]


def test_a_ros_packages_srdf_is_found_beside_its_urdf(tmp_path):
    (tmp_path / "urdf").mkdir()
    (tmp_path / "srdf").mkdir()
    urdf = tmp_path / "urdf" / "arm_full.urdf"
    urdf.write_text("<robot/>")
    assert vendor_srdf(urdf) is None
    (tmp_path / "srdf" / "arm.srdf").write_text(SRDF)
    assert vendor_srdf(urdf) == tmp_path / "srdf" / "arm.srdf"  # the only one there
    (tmp_path / "srdf" / "arm_full.srdf").write_text(SRDF)
    assert vendor_srdf(urdf) == tmp_path / "srdf" / "arm_full.srdf"  # its own name first


def test_an_unreadable_srdf_is_a_one_line_error_naming_the_file(tmp_path):
    from sct_drake.scene.scenario import ScenarioError

    path = tmp_path / "bad.srdf"
    path.write_text("<robot>")
    with pytest.raises(ScenarioError, match="bad.srdf: not a readable SRDF"):
        srdf_disabled_pairs(path, ["a"])


def _arm_file(tmp_path, *, start_joint_2: float):
    """The tests' 6-joint arm of 0.5 kg links (10 Nm joints) with two fingers, alone; its second
    joint starts at ``start_joint_2`` (1.57: the arm straight out, 4 kg out to 1.1 m)."""
    from urdf_parts import gripper_arm

    from sct_drake.apps.setup_command import robot_yaml
    from sct_drake.scene.robot_setup import derive_robot

    block = dict(derive_robot(str(gripper_arm(tmp_path))).block)
    block["start_configuration"] = [0.0, start_joint_2, 0.0, 0.0, 0.0, 0.0]
    path = tmp_path / "arm.yaml"
    path.write_text(robot_yaml(block, {}, header="a test arm") + "virtual_walls: false\n")
    return path


def test_the_statics_row_names_the_joint_whose_limit_cannot_hold_the_arm(tmp_path):
    from sct_drake.apps.setup_check import holds_itself

    name, ok, detail = holds_itself(load_scenario(str(_arm_file(tmp_path, start_joint_2=1.57))))
    assert (name, ok) == ("statics", False)
    assert "at joint_2 (limit 10 Nm)" in detail and "sags under its weight" in detail
    name, ok, _ = holds_itself(load_scenario(str(_arm_file(tmp_path, start_joint_2=0.0))))  # upright: no load on it
    assert (name, ok) == ("statics", True)
    assert holds_itself(load_scenario("container_shelf_jaco2"))[1]


def test_a_wide_shoulder_is_raised_until_it_clears_the_wheelchairs_wheel_over_its_joints_range(tmp_path):
    from urdf_parts import joint, link

    from sct_drake.apps.setup_command import _replace_robot, robot_yaml
    from sct_drake.apps.setup_mount import MARGIN_M, shoulder_lift_clear_of_mount
    from sct_drake.scene.robot_setup import derive_robot

    # A shoulder housing 0.5 m across, centred on its vertical joint: turned along the wheelchair's
    # side it spans the right wheel (radius 0.3 m about x = -0.1, z = 0.3), which at the housing's
    # x (0.03-0.07 m) rises to 0.57 m, 0.05 m above the mount (0.52 m).
    links = [link("torso", (0.1, 0.1, 0.1), z=-0.05), link("link_1", (0.04, 0.5, 0.1), z=0.05)]
    joints = [joint("joint_1", "torso", "link_1", axis=(0, 0, 1), xyz=(0, 0, 0), lower=-0.3, upper=0.3)]
    parent = "link_1"
    for k in range(2, 7):
        links.append(link(f"link_{k}", (0.04, 0.04, 0.2)))
        joints.append(joint(f"joint_{k}", parent, f"link_{k}", axis=(0, 1, 0) if k % 2 else (0, 0, 1), xyz=(0, 0, 0.1 if k == 2 else 0.2)))
        parent = f"link_{k}"
    model = tmp_path / "wide.urdf"
    model.write_text('<?xml version="1.0"?><robot name="wide">' + "".join(links) + "".join(joints) + "</robot>")
    block = dict(derive_robot(str(model)).block)
    block.update(mount_frame="wheelchair::arm_mount", mount_pose={"xyz": [0.0, 0.0, 0.0], "rpy_deg": [0.0, 0.0, 0.0]})
    scene = load_scenario("container_shelf_jaco2")
    path = tmp_path / "wide.yaml"
    path.write_text(_replace_robot(open(scene.source).read(), robot_yaml(block, {}, header="a wide shoulder")))
    lift = shoulder_lift_clear_of_mount(load_scenario(str(path)))
    assert 0.05 + MARGIN_M - 0.005 < lift < 0.05 + MARGIN_M + 0.02
    block["mount_pose"]["xyz"][2] = lift
    path.write_text(_replace_robot(open(scene.source).read(), robot_yaml(block, {}, header="a wide shoulder, raised")))
    assert shoulder_lift_clear_of_mount(load_scenario(str(path))) == 0.0
