"""The models in models/: they parse offline, and the robot, walls and objects are what the tasks need."""

import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.geometry import Role
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from sct_drake.scene.plant import model_frame
from sct_drake.scene.scenario import MODELS_DIR

MODEL_FILES = sorted(p for p in MODELS_DIR.rglob("*") if p.suffix in (".sdf", ".urdf"))


def _parse(path: Path) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    parser.AddModels(str(path))
    return plant


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_every_model_parses(path):
    plant = _parse(path)
    assert plant.num_bodies() > 1


def test_model_files_include_robot_wheelchair_walls_and_objects():
    names = {p.name for p in MODEL_FILES}
    assert {
        "edan.urdf",
        "wheelchair.sdf",
        "virtual_walls.sdf",
        "mug.sdf",
        "container.sdf",
        "drawer_cabinet.sdf",
        "vertical_bar.sdf",
        "shelf.sdf",
        "table.sdf",
    } <= names


def test_committed_robot_urdf_is_the_generator_output():
    generator = MODELS_DIR / "edan" / "generate_edan.py"
    sys.path.insert(0, str(generator.parent))
    try:
        import generate_edan
    finally:
        sys.path.pop(0)
    assert (MODELS_DIR / "edan" / "edan.urdf").read_text() == generate_edan.make_urdf()


def test_arm_has_eight_dofs_each_with_position_velocity_and_effort_limits(planning_models):
    handles = planning_models("mug_table").handles
    assert len(handles.arm_joints) == 8
    lower, upper = handles.arm_position_limits()
    assert np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)
    # LWR-III-like: +-170 deg on the rolling joints, +-120 deg on the pitching ones.
    assert np.allclose(np.degrees(upper), [170, 170, 120, 170, 120, 170, 120, 170])
    velocity = handles.arm_velocity_limits()
    assert np.all((velocity >= 1.5) & (velocity <= 2.5))
    effort = handles.arm_effort_limits()
    assert np.all(effort > 0) and effort.max() == pytest.approx(176.0)
    assert len(handles.hand_joints) == 3


def test_arm_reach_from_shoulder_is_about_a_metre(planning_models):
    model = planning_models("mug_table")
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    q = plant.GetPositions(context)
    q[handles.arm_position_indices] = 0.0  # stretched straight up
    plant.SetPositions(context, q)
    shoulder = handles.arm_joints[2].frame_on_child().CalcPoseInWorld(context).translation()
    tcp = handles.end_effector_frame.CalcPoseInWorld(context).translation()
    assert 0.9 <= np.linalg.norm(tcp - shoulder) <= 1.1


def test_every_arm_link_and_finger_has_collision_geometry(planning_models):
    model = planning_models("mug_table")
    plant, inspector = model.plant, model.scene_graph.model_inspector()
    handles = model.handles
    bodies = [joint.child_body() for joint in handles.arm_joints + handles.hand_joints]
    bodies.append(handles.end_effector_frame.body())
    for body in bodies:
        geometries = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()), Role.kProximity)
        assert geometries, f"{body.name()} has no collision geometry"


def test_every_robot_joint_is_actuated(planning_models):
    plant = planning_models("mug_table").plant
    handles = planning_models("mug_table").handles
    actuated = {plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(handles.robot)}
    assert {j.name() for j in handles.arm_joints + handles.hand_joints} == actuated


def test_virtual_walls_are_collision_boxes_drawn_translucent(planning_models):
    model = planning_models("mug_table")
    plant, inspector = model.plant, model.scene_graph.model_inspector()
    walls = model.handles.virtual_walls
    frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyIndices(walls)[0])
    assert len(inspector.GetGeometries(frame, Role.kProximity)) >= 2  # body and head at least
    illustrations = inspector.GetGeometries(frame, Role.kIllustration)
    assert illustrations
    for geometry in illustrations:
        rgba = inspector.GetIllustrationProperties(geometry).GetProperty("phong", "diffuse")
        assert rgba.a() < 0.5


def test_vertical_bar_has_no_collision_geometry_and_no_mass(planning_models):
    model = planning_models("drawer_v")
    plant, inspector = model.plant, model.scene_graph.model_inspector()
    bar = model.handles.objects["bar"]
    for body_index in plant.GetBodyIndices(bar):
        body = plant.get_body(body_index)
        assert body.default_mass() == 0.0
        assert inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body_index), Role.kProximity) == []


def test_objects_name_the_frames_that_tasks_refer_to(planning_models):
    for scenario, object_id, frame in [
        ("mug_table", "mug", "task_frame"),
        ("container_shelf", "container", "task_frame"),
        ("drawer_h", "drawer", "handle_frame"),
        ("drawer_v", "bar", "handle_frame"),
    ]:
        model = planning_models(scenario)
        assert model.plant.HasFrameNamed(frame, model.handles.objects[object_id])


def test_shelf_sideboard_is_its_own_body(planning_models):
    model = planning_models("container_sideboard")
    labels = {model.handles.body_label(b) for b in model.plant.GetBodyIndices(model.handles.objects["shelf"])}
    assert "shelf::sideboard" in labels


def test_drawer_opens_under_a_pulling_force_and_stops_at_its_limit():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.002)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    (cabinet,) = parser.AddModels(str(MODELS_DIR / "objects" / "drawer_cabinet.sdf"))
    plant.WeldFrames(plant.world_frame(), model_frame(plant, cabinet))
    plant.Finalize()
    drawer = plant.GetBodyByName("drawer")
    pull = ExternallyAppliedSpatialForce()
    pull.body_index = drawer.index()
    pull.F_Bq_W = SpatialForce(np.zeros(3), [-5.0, 0.0, 0.0])  # towards the robot, -x
    source = builder.AddSystem(ConstantValueSource(Value([pull])))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    slide = plant.GetJointByName("drawer_slide")
    context = plant.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(0.1)
    opening_early = slide.get_translation(context)
    simulator.AdvanceTo(3.0)
    opening = slide.get_translation(context)
    assert 0.01 < opening_early < 0.25
    assert opening == pytest.approx(0.25, abs=0.01)  # stopped at its joint limit, not beyond
