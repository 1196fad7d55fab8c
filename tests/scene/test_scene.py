"""The scene builder: simulation plant, planning model and control plant from one scenario."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import DIAGRAMS_DIR, available_scenarios, load_scenario
from sct_drake.station.diagram import make_posture_hold_diagram


@pytest.mark.parametrize("name", available_scenarios())
def test_start_configuration_is_free_of_collisions(name, planning_models):
    model = planning_models(name)
    contacts = model.robot_contacts()
    assert contacts == [], [(model.handles.body_label(c.body_a), model.handles.body_label(c.body_b)) for c in contacts]


def test_planning_model_reports_a_collision_of_the_arm_with_the_virtual_walls(planning_models):
    model = planning_models("mug_table")
    saved = model.plant.GetPositions(model.plant_context).copy()
    try:
        # Swing the arm about the mount joint towards the user, with the forearm folded in.
        q = saved.copy()
        q[model.handles.arm_position_indices[0]] = 1.6
        model.set_positions(q)
        labels = {model.handles.body_label(b) for c in model.robot_contacts() for b in (c.body_a, c.body_b)}
        assert "virtual_walls::virtual_walls" in labels
    finally:
        model.set_positions(saved)


def test_planning_model_filters_pairs_that_do_not_involve_the_robot(planning_models):
    scenario = load_scenario("mug_table")
    sunk = RigidTransform(scenario.object("mug").pose.to_rigid_transform().translation() - [0, 0, 0.01])
    # In the simulation the sunk mug penetrates the table ...
    built = make_posture_hold_diagram(scenario)
    context = built.diagram.CreateDefaultContext()
    plant = built.handles.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, plant.GetBodyByName("mug"), sunk)
    query = built.scene_graph.get_query_output_port().Eval(built.scene_graph.GetMyContextFromRoot(context))
    assert len(query.ComputePointPairPenetration()) > 0
    # ... but the planner reports robot pairs only.
    model = planning_models("mug_table")
    saved = model.plant.GetPositions(model.plant_context).copy()
    try:
        model.plant.SetFreeBodyPose(model.plant_context, model.plant.GetBodyByName("mug"), sunk)
        assert model.robot_contacts() == []
    finally:
        model.set_positions(saved)


def test_expected_contacts_pair_every_hand_body_with_the_object(planning_models):
    handles = planning_models("mug_table").handles
    pairs = handles.expected_contacts("mug")
    hand_labels = {handles.body_label(b) for b in handles.hand_bodies}
    assert {"edan::edan_palm", "edan::edan_thumb", "edan::edan_finger_a", "edan::edan_finger_b"} <= hand_labels
    assert len(pairs) == len(handles.hand_bodies) * len(handles.object_bodies("mug"))


def test_planning_model_has_its_own_plant_and_context(planning_models):
    scenario = load_scenario("mug_table")
    built = make_posture_hold_diagram(scenario)
    model = planning_models("mug_table")
    assert model.plant is not built.handles.plant
    simulation_context = built.diagram.CreateDefaultContext()
    plant_context = built.handles.plant.GetMyMutableContextFromRoot(simulation_context)
    before = built.handles.plant.GetPositions(plant_context).copy()
    q = model.plant.GetPositions(model.plant_context).copy()
    model.set_positions(q + 0.01)
    model.set_positions(q)
    np.testing.assert_array_equal(built.handles.plant.GetPositions(plant_context), before)


def test_control_plant_holds_only_the_robot_on_its_wheelchair():
    control = make_control_plant(load_scenario("mug_table"))
    assert control.plant.num_positions() == 11  # 8 arm + 3 finger joints
    assert control.objects == {} and control.virtual_walls is None


@pytest.mark.slow
@pytest.mark.parametrize("name", available_scenarios())
def test_robot_holds_its_start_posture_for_two_seconds(name):
    built = make_posture_hold_diagram(load_scenario(name))
    simulator = Simulator(built.diagram)
    plant_context = built.handles.plant.GetMyContextFromRoot(simulator.get_context())
    frame = built.handles.end_effector_frame
    start = frame.CalcPoseInWorld(plant_context).translation()
    simulator.AdvanceTo(2.0)
    assert np.linalg.norm(frame.CalcPoseInWorld(plant_context).translation() - start) < 0.01


def test_free_objects_rest_where_the_scenario_puts_them():
    scenario = load_scenario("mug_table")
    built = make_posture_hold_diagram(scenario)
    simulator = Simulator(built.diagram)
    plant = built.handles.plant
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(1.0)
    mug = plant.GetBodyByName("mug", built.handles.objects["mug"])
    np.testing.assert_allclose(plant.EvalBodyPoseInWorld(plant_context, mug).translation(), scenario.object("mug").pose.xyz, atol=0.005)


def test_model_frame_is_the_sdf_model_frame_or_the_urdf_root_link_welded_or_free():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.scene.plant import model_frame

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    link = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    # the child link is listed first: the root is found by the joints, not by the order
    urdf = (
        '<robot name="two">'
        + link.format("tip")
        + link.format("base")
        + '<joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    welded, free = parser.AddModelsFromString(urdf, "urdf")[0], parser.AddModelsFromString(urdf, "urdf")[0]
    sdf = '<sdf version="1.9"><model name="s"><link name="body"><inertial><mass>1</mass></inertial></link></model></sdf>'
    (model,) = parser.AddModelsFromString(sdf, "sdf")
    plant.WeldFrames(plant.world_frame(), model_frame(plant, welded))
    plant.Finalize()
    assert model_frame(plant, welded).body().name() == "base"
    assert model_frame(plant, free).body().name() == "base"  # after Finalize: the free body's joint does not count
    assert model_frame(plant, model).name() == "__model__"


TWO_MUGS = (
    (DIAGRAMS_DIR / "mug_table.yaml").read_text() + "  - id: mug2\n    object_class: mug\n    model: package://sct_drake_models/objects/mug.sdf\n"
    "    pose: {xyz: [0.95, -0.30, 0.72], rpy_deg: [0, 0, 0]}\n"
)


def test_two_objects_of_one_model_file_load_each_instance_named_by_its_id():
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.scene.plant import populate_plant
    from sct_drake.scene.scenario import load_scenario_from_string

    handles = populate_plant(MultibodyPlant(time_step=0.0), load_scenario_from_string(TWO_MUGS, source="two_mugs.yaml"))
    plant = handles.plant
    assert set(handles.objects) == {"table", "mug", "mug2"}
    for object_id, instance in handles.objects.items():
        assert plant.GetModelInstanceName(instance) == object_id and plant.GetModelInstanceByName(object_id) == instance
    assert handles.objects["mug"] != handles.objects["mug2"]
    assert handles.object_bodies("mug").isdisjoint(handles.object_bodies("mug2"))
    labels = {handles.body_label(body) for body in handles.object_bodies("mug2")}
    assert labels and all(label.startswith("mug2::") for label in labels)
    context = plant.CreateDefaultContext()
    for object_id, xyz in (("mug", [1.05, -0.42, 0.72]), ("mug2", [0.95, -0.30, 0.72])):
        assert np.allclose(handles.model_frames[object_id].CalcPoseInWorld(context).translation(), xyz)


def test_an_object_id_that_another_model_instance_has_is_refused_naming_the_id_field():
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.scene.plant import populate_plant
    from sct_drake.scene.scenario import ScenarioError, load_scenario_from_string

    for taken, index in (("edan", 1), ("wheelchair", 1), ("virtual_walls", 0)):
        text = TWO_MUGS.replace("- id: mug\n", f"- id: {taken}\n") if index else TWO_MUGS.replace("- id: table\n", f"- id: {taken}\n")
        scenario = load_scenario_from_string(text, source="taken.yaml")
        with pytest.raises(ScenarioError, match=rf"^taken.yaml: field 'objects\[{index}\].id': '{taken}' is already the name of a model instance"):
            populate_plant(MultibodyPlant(time_step=0.0), scenario)


def test_check_plans_either_of_two_mugs_of_one_model_file(tmp_path):
    import json

    from cli_helpers import run_cli

    path = tmp_path / "two_mugs.yaml"
    path.write_text(TWO_MUGS)
    for task in ("mug", "mug2"):
        status, out, err = run_cli(["check", str(path), "--task", task, "--json"])
        assert status == 0, err
        report = json.loads(out)
        assert report["task"] == task and report["feasible"] is True and report["refined_bounds"], report
    status, out, err = run_cli(["model", str(path), "--duration", "0.2", "--json"])
    assert status == 0, err
    assert [o["id"] for o in json.loads(out)["objects"]] == ["table", "mug", "mug2"]
