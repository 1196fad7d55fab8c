"""The Kinova JACO2 (j2s7s300) model in models/jaco2 and its scenarios: the URDF is the generator's
output, its numbers are those the generator documents from Kinova's description, every link and
finger collides, the tool centre point sits between the fingers, and the scenarios load and check."""

import json
import math
import sys

import numpy as np
import pytest
from pydrake.geometry import Cylinder, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from sct_drake.cli import main
from sct_drake.scene.plant import model_frame
from sct_drake.scene.scenario import MODELS_DIR, load_scenario

JACO2_DIR = MODELS_DIR / "jaco2"
URDF = JACO2_DIR / "jaco2.urdf"
SCENARIOS = ["mug_table_jaco2", "container_shelf_jaco2", "container_sideboard_jaco2", "drawer_h_jaco2", "drawer_v_jaco2"]


@pytest.fixture(scope="module")
def generator():
    sys.path.insert(0, str(JACO2_DIR))
    try:
        import generate_jaco2
    finally:
        sys.path.pop(0)
    return generate_jaco2


@pytest.fixture(scope="module")
def model(planning_models):
    return planning_models("mug_table_jaco2")


def test_committed_urdf_is_the_generator_output(generator):
    assert URDF.read_text() == generator.make_urdf()


def test_seven_arm_joints_with_the_documented_limits_velocities_and_efforts(model):
    handles = model.handles
    assert [j.name() for j in handles.arm_joints] == [f"j2s7s300_joint_{i}" for i in range(1, 8)]
    lower, upper = handles.arm_position_limits()
    # Joints 2, 4 and 6 as in Kinova's j2s7s300.xacro; the continuous joints 1, 3, 5, 7 one turn either way.
    expected = [(-360, 360), (47, 313), (-360, 360), (30, 330), (-360, 360), (65, 295), (-360, 360)]
    assert np.allclose(np.degrees(lower), [lo for lo, _ in expected])
    assert np.allclose(np.degrees(upper), [hi for _, hi in expected])
    assert np.allclose(np.degrees(handles.arm_velocity_limits()), [36, 36, 36, 36, 48, 48, 48])
    assert np.allclose(handles.arm_effort_limits(), [40, 80, 40, 40, 20, 20, 20])


def test_three_fingers_close_from_zero_to_1_51_rad_with_2_nm(model):
    plant, handles = model.plant, model.handles
    assert [j.name() for j in handles.hand_joints] == [f"j2s7s300_joint_finger_{i}" for i in (1, 2, 3)]
    for joint in handles.hand_joints:
        assert joint.position_lower_limits()[0] == 0.0 and joint.position_upper_limits()[0] == pytest.approx(1.51)
    efforts = {
        plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices(handles.robot)
    }
    assert {name: efforts[name] for name in (j.name() for j in handles.hand_joints)} == pytest.approx(
        {f"j2s7s300_joint_finger_{i}": 2.0 for i in (1, 2, 3)}
    )


def test_every_joint_has_an_actuator_with_a_rotor_inertia(model):
    plant, handles = model.plant, model.handles
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(handles.robot)]
    assert {a.joint().name() for a in actuators} == {j.name() for j in handles.arm_joints + handles.hand_joints}
    assert all(a.default_rotor_inertia() > 0 and a.default_gear_ratio() == 1.0 for a in actuators)


def test_masses_are_kinovas(model, generator):
    plant, handles = model.plant, model.handles
    masses = {plant.get_body(b).name(): plant.get_body(b).default_mass() for b in plant.GetBodyIndices(handles.robot)}
    for key, (mass, _, _) in generator.INERTIALS.items():
        assert masses[f"j2s7s300_{key}"] == pytest.approx(mass)
    for finger in (1, 2, 3):  # proximal and distal phalanx, 0.01 kg each
        assert masses[f"j2s7s300_link_finger_{finger}"] == pytest.approx(0.02)
    assert sum(masses.values()) == pytest.approx(5.5575, abs=1e-3)


def test_every_link_and_finger_has_collision_geometry(model):
    plant, inspector = model.plant, model.scene_graph.model_inspector()
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(model.handles.robot)]
    assert len(bodies) == 11  # base, 7 links, 3 fingers
    for body in bodies:
        geometries = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()), Role.kProximity)
        assert geometries, f"{body.name()} has no collision geometry"


def test_candle_pose_is_straight_up_and_collision_free(model):
    """Kinova's convention: joints 2, 4, 6 at pi and the others at 0 point the arm straight up."""
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    handles.set_arm_positions(context, np.array([0, math.pi, 0, math.pi, 0, math.pi, 0]))
    base = plant.GetFrameByName("j2s7s300_link_base").CalcPoseInWorld(context)
    tcp = handles.end_effector_frame.CalcPoseInWorld(context)
    offset = base.inverse() @ tcp
    # base to joint 2 0.27550, upper arm 0.410, forearm 0.2073, wrist 0.2075, tool centre point 0.17 on.
    assert offset.translation()[2] == pytest.approx(0.15675 + 0.11875 + 0.41 + 0.2073 + 0.2075 + 0.17, abs=1e-6)
    assert np.linalg.norm(offset.translation()[:2]) < 0.015


def test_tool_centre_point_axes_follow_the_templates_convention(model):
    """z out of the palm (the approach), x the closing direction: from the two fingers toward the thumb."""
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    X_WT = handles.end_effector_frame.CalcPoseInWorld(context)
    hand = plant.GetFrameByName("j2s7s300_link_7").CalcPoseInWorld(context)
    thumb, finger_2, finger_3 = (
        plant.GetJointByName(f"j2s7s300_joint_finger_{i}").frame_on_parent().CalcPoseInWorld(context).translation() for i in (1, 2, 3)
    )
    out_of_palm = X_WT.translation() - hand.translation()
    assert X_WT.rotation().col(2) @ out_of_palm / np.linalg.norm(out_of_palm) > 0.999
    closing = thumb - (finger_2 + finger_3) / 2
    closing -= (closing @ X_WT.rotation().col(2)) * X_WT.rotation().col(2)
    assert X_WT.rotation().col(0) @ closing / np.linalg.norm(closing) > 0.99


def _hand_around_a_mug():
    """The hand alone (welded at the origin) and a 0.08 m cylinder along the TCP's y axis, centred
    on the tool centre point as a mug the templates grasp from the side."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    parser.AddModels(str(URDF))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("j2s7s300_link_base"))
    mug = plant.AddRigidBody("mug", plant.AddModelInstance("mug"), SpatialInertia.SolidCylinderWithMass(0.25, 0.04, 0.1, [0, 0, 1]))
    plant.RegisterCollisionGeometry(mug, RigidTransform(), Cylinder(0.04, 0.10), "mug", CoulombFriction(1.0, 1.0))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return plant, scene_graph, diagram, context, mug


def test_open_fingers_clear_a_mug_at_the_tool_centre_point_and_the_closing_fingers_reach_it():
    plant, scene_graph, _, context, mug = _hand_around_a_mug()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    tcp = plant.GetFrameByName("jaco2_tcp")
    inspector = scene_graph.model_inspector()
    mug_geometry = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(mug.index()), Role.kProximity)[0]

    candle = [0, math.pi, 0, math.pi, 0, math.pi, 0]

    def distances(finger_angle):
        for i, angle in enumerate(candle, start=1):
            plant.GetJointByName(f"j2s7s300_joint_{i}").set_angle(plant_context, angle)
        for i in (1, 2, 3):
            plant.GetJointByName(f"j2s7s300_joint_finger_{i}").set_angle(plant_context, finger_angle)
        X_WT = tcp.CalcPoseInWorld(plant_context)
        # The mug's axis (z of the cylinder) along the TCP's y axis (up when grasped from the side).
        X_WM = X_WT @ RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2), [0, 0, 0])
        plant.SetFreeBodyPose(plant_context, mug, X_WM)
        query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
        result = {}
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.1):
            if mug_geometry in (pair.id_A, pair.id_B):
                other = pair.id_B if pair.id_A == mug_geometry else pair.id_A
                body = plant.GetBodyFromFrameId(inspector.GetFrameId(other)).name()
                result[body] = min(result.get(body, np.inf), pair.distance)
        return result

    opened = distances(0.0)
    assert min(opened.values()) > 0.01  # 10 mm clear of the palm and every open finger
    closed = distances(1.2)  # the scenarios' hand_closed
    for finger in (1, 2, 3):
        assert closed[f"j2s7s300_link_finger_{finger}"] < 0.0  # the fingers close through it: they squeeze


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_loads_and_starts_collision_free_near_its_object(name, planning_models):
    scenario = load_scenario(name)
    assert scenario.robot.model == "package://sct_drake_models/jaco2/jaco2.urdf"
    assert scenario.robot.end_effector_frame == "jaco2_tcp"
    assert scenario.robot.mount_frame == "wheelchair::arm_mount"
    assert len(scenario.robot.start_configuration) == 7
    model = planning_models(name)
    model.check_start()  # raises if the start touches anything
    model.set_positions(model.plant.GetDefaultPositions())
    tcp = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context).translation()
    objects = [
        model_frame(model.plant, instance).CalcPoseInWorld(model.plant_context).translation()
        for object_id, instance in model.handles.objects.items()
        if object_id not in ("table", "shelf")
    ]
    assert min(np.linalg.norm(tcp[:2] - p[:2]) for p in objects) < 0.35  # the hand near the object, as on the EDAN


def _check(name, capsys):
    capsys.readouterr()
    assert main(["check", name, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_check_mug_table_jaco2_is_feasible(capsys):
    result = _check("mug_table_jaco2", capsys)
    assert result["feasible"] is True and result["failed_step"] is None
    assert result["refined_bounds"] is not None


@pytest.mark.slow
def test_check_container_sideboard_jaco2_is_refused_naming_the_sideboard(capsys):
    result = _check("container_sideboard_jaco2", capsys)
    assert result["feasible"] is False
    assert result["failed_step"] in ("A1", "A2")
    assert result["reason"]["kind"] == "collision"
    assert "shelf::sideboard" in result["reason"]["bodies"]
