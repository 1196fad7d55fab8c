"""The mismatch block changes the simulated world only (sct_drake.station.mismatch): the world's
inertias, damping, friction, objects, actuators and encoders; never the planner's model, its
context, or the controller's model."""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import Role

from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.mismatch import LEVELS, Mismatch, object_errors
from sct_drake.scene.plant import model_frame
from sct_drake.scene.scenario import load_scenario, replace
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.station.mismatch import mismatched_links


def _built(level: str, seed: int = 3, scenario: str = "drawer_v"):
    base = load_scenario(scenario)
    planner = PlanningSubsystem(base)
    built = MakeSharedControlDiagram(replace(base, mismatch=Mismatch(level=level, seed=seed)), planner=planner, activation="always")
    root = built.diagram.CreateDefaultContext()
    built.initialize(root)
    return base, planner, built, root


def _planner_snapshot(planner):
    model = planner.model
    plant, context = model.plant, model.plant_context
    inertias = [plant.get_body(b).CalcSpatialInertiaInBodyFrame(context).CopyToFullMatrix6() for b in plant.GetBodyIndices(model.handles.robot)]
    return plant.GetPositions(context).copy(), inertias


def test_mismatch_none_adds_no_system_and_draws_nothing():
    _, _, built, _ = _built("none")
    names = {system.get_name() for system in built.diagram.GetSystems()}
    assert "mismatched_actuation" not in names and "encoder_noise" not in names
    assert built.world is None


def test_moderate_mismatch_changes_the_world_plant_and_leaves_the_planner_and_controller_untouched():
    base = load_scenario("drawer_v")
    planner = PlanningSubsystem(base)
    before = _planner_snapshot(planner)
    built = MakeSharedControlDiagram(replace(base, mismatch=Mismatch(level="moderate", seed=3)), planner=planner, activation="always")
    root = built.diagram.CreateDefaultContext()
    built.initialize(root)
    names = {system.get_name() for system in built.diagram.GetSystems()}
    assert {"mismatched_actuation", "encoder_noise"} <= names
    plant = built.handles.plant
    world = plant.GetMyContextFromRoot(root)
    links = mismatched_links(built.handles)
    masses = np.array([body.get_mass(world) for body in links])
    nominal = np.array([body.default_mass() for body in links])
    assert not np.allclose(masses, nominal)
    assert np.all(np.abs(masses / nominal - 1.0) <= LEVELS["moderate"]["mass_scale"] + 1e-12)
    damping = np.array([joint.GetDampingVector(world)[0] - joint.default_damping_vector()[0] for joint in built.handles.arm_joints])
    assert np.all((damping >= 0.0) & (damping <= LEVELS["moderate"]["viscous_friction_nms"])) and np.any(damping > 0.0)
    after = _planner_snapshot(planner)
    np.testing.assert_array_equal(before[0], after[0])
    for a, b in zip(before[1], after[1]):
        np.testing.assert_array_equal(a, b)
    # The controller's own model keeps the nominal inertias (its scratch context: default parameters).
    law = built.diagram.GetSubsystemByName("impedance_controller").law
    control_context = law.plant.CreateDefaultContext()
    np.testing.assert_array_equal([law.plant.GetBodyByName(body.name()).get_mass(control_context) for body in links], nominal)


def test_the_world_places_the_task_object_where_the_draw_says_and_the_planner_where_the_scenario_does():
    base, planner, built, root = _built("severe", seed=11)
    plant = built.handles.plant

    X_world = model_frame(plant, built.handles.objects["bar"]).CalcPoseInWorld(plant.GetMyContextFromRoot(root))
    model = planner.model
    X_planner = model_frame(model.plant, model.handles.objects["bar"]).CalcPoseInWorld(model.plant_context)
    dxyz, _ = object_errors(replace(base, mismatch=Mismatch(level="severe", seed=11)))["bar"]
    np.testing.assert_allclose(X_world.translation() - X_planner.translation(), dxyz, atol=1e-9)
    np.testing.assert_allclose(X_planner.translation(), base.object("bar").pose.xyz, atol=1e-9)
    assert 0.0 < np.abs(dxyz).max() <= LEVELS["severe"]["object_position_mm"] / 1000.0


def test_contact_friction_is_scaled_in_the_world_scene_graph_within_the_level():
    nominal = MakeSharedControlDiagram(load_scenario("mug_table"), activation="always")
    _, _, built, _ = _built("moderate", seed=5, scenario="mug_table")

    def frictions(diagram):
        inspector = diagram.scene_graph.model_inspector()
        ids = sorted(inspector.GetAllGeometryIds(Role.kProximity), key=lambda g: inspector.GetName(g))
        return np.array([inspector.GetProximityProperties(g).GetProperty("material", "coulomb_friction").dynamic_friction() for g in ids])

    ratio = frictions(built) / frictions(nominal)
    h = LEVELS["moderate"]["contact_friction_scale"]
    assert np.all((ratio >= 1 - h - 1e-9) & (ratio <= 1 + h + 1e-9)) and not np.allclose(ratio, 1.0)


@pytest.mark.parametrize("field", ["object_position_mm", "mass_scale"])
def test_an_override_of_zero_turns_one_parameter_off(field):
    base = load_scenario("drawer_v")
    block = dataclasses.replace(Mismatch(level="moderate", seed=2), **{field: 0.0})
    if field == "object_position_mm":
        dxyz, _ = object_errors(replace(base, mismatch=block))["bar"]
        assert not np.any(dxyz)
    else:
        built = MakeSharedControlDiagram(replace(base, mismatch=block), activation="always")
        root = built.diagram.CreateDefaultContext()
        built.initialize(root)
        world = built.handles.plant.GetMyContextFromRoot(root)
        assert all(body.get_mass(world) == body.default_mass() for body in mismatched_links(built.handles))


def test_a_mismatched_world_over_an_lcm_driver_is_a_one_line_error_naming_the_field():
    from sct_drake.scene.drivers import TorqueLcm
    from sct_drake.scene.paths import ScenarioError

    scenario = replace(load_scenario("drawer_v"), driver=TorqueLcm(lcm_url="memq://"), mismatch=Mismatch(level="moderate"))
    with pytest.raises(ScenarioError, match="field 'mismatch'") as error:
        MakeSharedControlDiagram(scenario, activation="always")
    assert "\n" not in str(error.value)
