"""What an arm cut from a whole robot carries (PAL's Talos arm as example-robot-data ships it):
the cached copy's fixes let Drake load it, and each fix is said."""

from __future__ import annotations

from xml.etree import ElementTree

import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from sct_drake.scene.vendor_urdf import normalize

CUT_ARM = """<robot name="cut_arm">
  <link name="base"/><link name="upper"/><link name="jaw"/><link name="pad"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/><dynamics damping="0.5" friction="{friction}"/></joint>
  <joint name="grip" type="revolute"><parent link="upper"/><child link="jaw"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="0" effort="1" velocity="1"/></joint>
  <joint name="pad_weld" type="fixed"><parent link="jaw"/><child link="pad"/>{mimic}</joint>
  <transmission name="torso_trans"><type>transmission_interface/SimpleTransmission</type>
    <actuator name="torso_motor"/><joint name="{missing}"/></transmission>
  <transmission name="wrist_trans"><type>transmission_interface/DifferentialTransmission</type>
    <actuator name="m1"/><actuator name="m2"/><joint name="shoulder"/><joint name="grip"/></transmission>
</robot>"""


def _urdf(*, friction="0.0", mimic="", missing="shoulder") -> str:
    return CUT_ARM.format(friction=friction, mimic=mimic, missing=missing)


def _load(text: str) -> MultibodyPlant:
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModelsFromString(text, "urdf")
    return plant


def _fixed(text: str) -> tuple[str, list[str]]:
    root = ElementTree.fromstring(text)
    changes = normalize(root)
    return ElementTree.tostring(root, encoding="unicode"), changes


def test_a_mimic_inside_a_fixed_joint_which_drake_refuses_is_dropped_and_said():
    text = _urdf(mimic='<mimic joint="grip" multiplier="1"/>')
    with pytest.raises(RuntimeError, match="cannot mimic"):
        _load(text)
    fixed, changes = _fixed(text)
    _load(fixed)
    assert any("pad_weld" in change and "mimic" in change for change in changes)


def test_a_transmission_of_a_joint_the_cut_file_lacks_which_drake_refuses_is_dropped():
    text = _urdf(missing="torso_joint")
    with pytest.raises(RuntimeError, match="torso_joint"):
        _load(text)
    fixed, changes = _fixed(text)
    plant = _load(fixed)
    assert any("torso_trans" in change for change in changes)
    assert plant.num_joints() == 3 and plant.num_actuators() == 0  # the loader actuates arm and hand joints from their effort limits


def test_a_differential_transmission_and_joint_friction_are_dropped_without_drake_warnings(caplog):
    text = _urdf(friction="0.3")
    with caplog.at_level("WARNING", logger="drake"):
        _load(text)
    assert any("friction" in record.getMessage() for record in caplog.records)
    assert any("SimpleTransmission" in record.getMessage() for record in caplog.records)
    caplog.clear()
    fixed, changes = _fixed(text)
    with caplog.at_level("WARNING", logger="drake"):
        _load(fixed)
    assert not [record for record in caplog.records if "friction" in record.getMessage() or "Transmission" in record.getMessage()]
    root = ElementTree.fromstring(fixed)
    assert root.find("joint/dynamics").get("damping") == "0.5"  # the damping stands
    assert [t.get("name") for t in root.findall("transmission")] == ["torso_trans"]
    assert any("wrist_trans" in change for change in changes) and any("friction of 1 joint" in change for change in changes)


def test_a_file_drake_loads_cleanly_is_left_as_it_is():
    text = _urdf().replace(CUT_ARM[CUT_ARM.index('  <transmission name="wrist') :].split("</transmission>")[0] + "</transmission>\n", "")
    assert "wrist_trans" not in text
    _, changes = _fixed(text)
    assert changes == []


def test_the_followers_of_a_hand_are_read_from_movable_joints_only(tmp_path):
    from sct_drake.scene.actuators import _mimics_in_model

    path = tmp_path / "arm.urdf"
    path.write_text(
        _urdf(mimic='<mimic joint="grip" multiplier="1"/>').replace(
            'name="grip" type="revolute">', 'name="grip" type="revolute"><mimic joint="shoulder"/>'
        )
    )
    assert _mimics_in_model(path) == {"grip": ("shoulder", 1.0, 0.0)}  # not the weld 'pad_weld'


MIRRORED_FOLLOWER = """<robot name="gripper">
  <link name="palm"/><link name="left"/><link name="right"/>
  <joint name="left_joint" type="revolute"><parent link="palm"/><child link="left"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="right_joint" type="revolute"><parent link="palm"/><child link="right"/><axis xyz="0 0 1"/>
    <limit lower="{lower}" upper="0.5" effort="10" velocity="1"/><mimic joint="left_joint" multiplier="-1" offset="0"/></joint>
</robot>"""


def test_a_mimic_follower_whose_limits_exclude_where_its_leader_drives_it_is_widened_and_said():
    root = ElementTree.fromstring(MIRRORED_FOLLOWER.format(lower="0"))
    changes = normalize(root)
    limits = {j.get("name"): (float(j.find("limit").get("lower")), float(j.find("limit").get("upper"))) for j in root.findall("joint")}
    assert limits["right_joint"] == (-0.5, 0.5)  # -1 x [0, 0.5], with its own range kept
    assert limits["left_joint"] == (0.0, 0.5)
    assert any("right_joint" in change and "widened" in change for change in changes)


def test_a_mimic_follower_within_its_limits_is_left_as_it_is():
    root = ElementTree.fromstring(MIRRORED_FOLLOWER.format(lower="-0.5"))
    assert normalize(root) == []
