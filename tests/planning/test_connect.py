"""The connect step alone (paper sec. V-A, "Connecting and checking"): slerp EE path, local DLS IK,
and the four reasons a path fails (collision, joint limit, unreachable, singularity)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from sct_drake.geometry.interpolation import rotation_angle
from sct_drake.planning.connect import Connector
from sct_drake.planning.feasibility import allowed_contacts, check_feasibility
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import DIAGRAMS_DIR, load_scenario, load_scenario_from_string
from sct_drake.scene.settings import Tolerances

# A thin panel standing across the straight path in front of the hand of the mug_table start (the
# EE there is at about (0.80, -0.45, 0.88), approach axis along world +x).
PANEL_SDF = """<?xml version="1.0"?>
<sdf version="1.9">
  <model name="panel">
    <link name="panel">
      <inertial><mass>1</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz></inertia></inertial>
      <collision name="collision"><geometry><box><size>0.02 0.30 0.30</size></box></geometry></collision>
      <visual name="visual"><geometry><box><size>0.02 0.30 0.30</size></box></geometry></visual>
    </link>
  </model>
</sdf>
"""
PANEL_X = 0.90


@pytest.fixture(scope="module")
def mug_table():
    """(model, connector, full start configuration) of the mug_table scenario."""
    model = PlanningModel(load_scenario("mug_table"))
    return model, Connector(model), model.plant.GetDefaultPositions()


@pytest.fixture(scope="module")
def panel_scene(tmp_path_factory):
    """mug_table plus a fixed panel (an SDF given by absolute path) across the path ahead of the hand."""
    sdf = tmp_path_factory.mktemp("models") / "panel.sdf"
    sdf.write_text(PANEL_SDF)
    text = (DIAGRAMS_DIR / "mug_table.yaml").read_text()
    text += (
        "  - id: obstacle\n"
        "    object_class: furniture\n"
        f"    model: {sdf}\n"
        f"    pose: {{xyz: [{PANEL_X}, -0.45, 0.88], rpy_deg: [0, 0, 0]}}\n"
        "    fixed: true\n"
    )
    model = PlanningModel(load_scenario_from_string(text, source="panel.yaml"))
    return model, Connector(model), model.plant.GetDefaultPositions()


def _start(scene):
    model, connector, q_full = scene
    connector.set_configuration(q_full)
    return connector, connector.arm(), connector.end_effector_pose()


def test_free_straight_path_succeeds_and_the_joint_path_tracks_every_waypoint(mug_table):
    connector, q_arm, X_start = _start(mug_table)
    X_goal = X_start @ RigidTransform([0.0, 0.0, 0.05])  # 5 cm along the approach axis (EE z)
    result = connector.connect(X_start, X_goal, q_arm)
    assert result.success and result.reason is None and result.failed_waypoint is None
    assert len(result.ee_path) == 5  # 1 cm per waypoint at the default speeds
    assert len(result.q_path) == len(result.ee_path)
    np.testing.assert_allclose(result.ee_path[-1].GetAsMatrix4(), X_goal.GetAsMatrix4(), atol=1e-12)
    lower, upper = mug_table[0].handles.arm_position_limits()
    for q, X_target in zip(result.q_path, result.ee_path):
        X = connector.end_effector_pose(q)
        assert np.linalg.norm(X.translation() - X_target.translation()) <= Tolerances().transition_position_m
        assert rotation_angle(X.rotation(), X_target.rotation()) <= Tolerances().transition_rotation_rad
        assert np.all(q >= lower) and np.all(q <= upper)


def test_the_same_path_without_the_panel_is_free(mug_table):
    connector, q_arm, X_start = _start(mug_table)
    result = connector.connect(X_start, X_start @ RigidTransform([0.0, 0.0, 0.15]), q_arm)
    assert result.success, result.reason


def test_path_through_a_box_fails_as_collision_naming_the_box(panel_scene):
    connector, q_arm, X_start = _start(panel_scene)
    assert connector.check_configuration(q_arm) is None  # the start itself is clear of the panel
    result = connector.connect(X_start, X_start @ RigidTransform([0.0, 0.0, 0.15]), q_arm)
    assert not result.success
    assert result.reason.kind == "collision"
    assert "obstacle::panel" in result.reason.bodies
    assert "obstacle::panel" in result.reason.detail
    # It fails where the hand reaches the panel, not at the start nor at the end of the path.
    assert 0 < result.failed_waypoint < len(result.ee_path) - 1
    assert len(result.q_path) == result.failed_waypoint


def test_target_out_of_reach_fails_as_unreachable(mug_table):
    connector, q_arm, X_start = _start(mug_table)
    # 1.5 m straight up from the hand (EE at z = 2.38 m): far outside the arm's reach.
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + [0.0, 0.0, 1.5])
    result = connector.connect(X_start, X_goal, q_arm)
    assert not result.success
    assert result.reason.kind == "unreachable", result.reason
    # Beyond even the whole arm (1.37 m from its first joint): refused before the path is built.
    assert "beyond the whole arm's reach of 1.37 m" in result.reason.detail and len(result.positions) == 0


def test_target_straight_ahead_out_of_reach_is_unreachable_not_a_singularity(mug_table):
    connector, q_arm, X_start = _start(mug_table)
    # 0.6 m ahead: the arm stretches toward it and its manipulability drops below the threshold
    # before the tracking error grows; the reason the user needs is the distance, not the singularity.
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + [0.6, 0.0, 0.0])
    result = connector.connect(X_start, X_goal, q_arm)
    assert not result.success and result.reason.kind == "unreachable", result.reason
    assert "beyond" in result.reason.detail and "reach" in result.reason.detail


def test_a_goal_within_the_whole_arm_but_beyond_the_shoulder_s_reach_is_named_by_its_distance_from_the_shoulder(mug_table):
    connector, q_arm, X_start = _start(mug_table)
    # 0.45 m ahead: 1.08 m from the shoulder (the stretched arm reaches 1.00 m), but within 1.37 m
    # of the first joint: the path is tried, and its failure named by the distance.
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + [0.45, 0.0, 0.0])
    result = connector.connect(X_start, X_goal, q_arm)
    assert not result.success and result.reason.kind == "unreachable" and len(result.positions) > 1
    assert "m from the shoulder, beyond the arm's reach of 1.00 m" in result.reason.detail


def test_a_reachable_goal_is_never_beyond_reach_and_the_straight_arm_is_a_singularity(mug_table):
    model, connector, q_full = mug_table
    connector.set_configuration(q_full)
    X_start = connector.end_effector_pose()
    assert connector.beyond_reach(X_start.translation()) is None
    assert connector.beyond_reach(X_start.translation() + [0.0, 0.0, 0.05]) is None
    straight = np.zeros(len(model.handles.arm_joints))  # every arm joint at zero: the arm stretched straight up
    reason = connector.check_configuration(straight)
    assert reason is not None and reason.kind == "singularity", reason


def test_start_near_a_joint_limit_driven_into_it_fails_as_joint_limit_naming_the_joint(mug_table):
    model, connector, q_full = mug_table
    connector.set_configuration(q_full)
    names = [joint.name() for joint in model.handles.arm_joints]
    elbow = names.index("edan_joint_4")
    lower, upper = model.handles.arm_position_limits()
    q_arm = connector.arm()
    q_arm[elbow] = upper[elbow] - 0.05  # elbow flexed to 0.05 rad short of its limit
    assert connector.check_configuration(q_arm) is None
    X_start = connector.end_effector_pose(q_arm)
    shoulder = model.handles.arm_joints[names.index("edan_joint_2")].frame_on_child().CalcPoseInWorld(model.plant_context).translation()
    towards_shoulder = (shoulder - X_start.translation()) / np.linalg.norm(shoulder - X_start.translation())
    # Bringing the wrist 10 cm closer to the shoulder needs the elbow to flex further.
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + 0.10 * towards_shoulder)
    result = connector.connect(X_start, X_goal, q_arm)
    assert not result.success
    assert result.reason.kind == "joint_limit"
    assert "edan_joint_4" in result.reason.detail
    # The elbow stops at its limit at once; the path fails when the EE lags it by more than
    # MAX_PATH_DEVIATION_M (5 cm), before the goal 10 cm away.
    assert result.failed_waypoint < 9
    assert all(q[elbow] <= upper[elbow] for q in result.q_path)
    # Away from the shoulder the elbow extends, away from its limit: the same start is fine.
    X_away = RigidTransform(X_start.rotation(), X_start.translation() - 0.10 * towards_shoulder)
    assert connector.connect(X_start, X_away, q_arm).success


@pytest.fixture(scope="module")
def mug_grasp(mug_table):
    """(connector, task, feasibility) of the mug task from the mug_table start (feasible)."""
    model, connector, q_full = mug_table
    task = model.tasks()["mug"]
    feasibility = check_feasibility(connector, task, q_full)
    assert feasibility.feasible
    return connector, task, feasibility


def test_expected_contacts_are_allowed_only_on_segments_marked_expected_contact(mug_grasp):
    connector, task, feasibility = mug_grasp
    marked = [via.expected_contact for via in task.template.via_points]
    assert marked == [False, False, True, True]
    for index, expected in enumerate(marked):
        assert bool(allowed_contacts(connector, task, index)) == expected


def test_hand_pushed_into_the_mug_collides_unless_the_contact_is_expected(mug_grasp):
    connector, task, feasibility = mug_grasp
    grasp = task.template.via_index("grasp")
    pre_grasp = task.template.via_index("pre_grasp")
    X_grasp = task.tsr.poses(feasibility.b_entry)[grasp]
    q_grasp = feasibility.via_q[grasp]
    X_deeper = X_grasp @ RigidTransform([0.0, 0.0, 0.02])  # the palm 2 cm further into the mug
    # On a segment without expected contact (towards pre_grasp) the palm hitting the mug is a collision ...
    blocked = connector.connect(X_grasp, X_deeper, q_grasp, allowed=allowed_contacts(connector, task, pre_grasp))
    assert not blocked.success and blocked.reason.kind == "collision"
    assert "mug::mug" in blocked.reason.bodies and "edan::edan_palm" in blocked.reason.bodies
    # ... on the grasp segment it is expected.
    allowed = connector.connect(X_grasp, X_deeper, q_grasp, allowed=allowed_contacts(connector, task, grasp))
    assert allowed.success, allowed.reason


def test_expected_contacts_cover_the_hand_only_not_the_arm(mug_grasp):
    connector, task, feasibility = mug_grasp
    grasp = task.template.via_index("grasp")
    X_grasp = task.tsr.poses(feasibility.b_entry)[grasp]
    # 5 cm further the wrist link reaches the mug: still a collision on the grasp segment.
    result = connector.connect(
        X_grasp, X_grasp @ RigidTransform([0.0, 0.0, 0.05]), feasibility.via_q[grasp], allowed=allowed_contacts(connector, task, grasp)
    )
    assert not result.success and result.reason.kind == "collision"
    assert "mug::mug" in result.reason.bodies
    assert any(body.startswith("edan::edan_link_") for body in result.reason.bodies)
