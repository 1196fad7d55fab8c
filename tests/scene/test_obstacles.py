"""Moving obstacles (sct_drake.scene.obstacles): trajectories, validation, the driver LeafSystem, and an
obstacle that follows its waypoints in the simulation."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from sct_drake.scene.obstacles import ObstaclePose, ObstacleSpec, ObstacleTrajectory, Waypoint
from sct_drake.scene.scenario import ScenarioError, load_scenario, load_scenario_from_string
from sct_drake.station.diagram import make_posture_hold_diagram
from sct_drake.systems.obstacle_driver import ObstacleDriver


def _crossing_yaml(obstacle: str) -> str:
    text = open(load_scenario("mug_table_crossing").source).read()
    return text[: text.index("obstacles:")] + obstacle


def test_the_trajectory_is_piecewise_linear_from_the_start_pose_and_holds_the_last_waypoint():
    spec = ObstacleSpec(id="box", pose=ObstaclePose(xyz=[0, 0, 0]), waypoints=[Waypoint(t=1.0, xyz=[0, 0, 0]), Waypoint(t=3.0, xyz=[0, 0.2, 0])])
    trajectory = ObstacleTrajectory(spec)
    np.testing.assert_allclose(trajectory.pose(0.5).translation(), [0, 0, 0])
    np.testing.assert_allclose(trajectory.pose(2.0).translation(), [0, 0.1, 0])
    np.testing.assert_allclose(trajectory.pose(9.0).translation(), [0, 0.2, 0])
    np.testing.assert_allclose(trajectory.velocity(2.0)[1], [0, 0.1, 0])
    np.testing.assert_allclose(trajectory.velocity(9.0)[1], [0, 0, 0])
    assert trajectory.max_speed() == pytest.approx(0.1)


@pytest.mark.parametrize(
    "waypoints, field",
    [
        ("[{t: 2.0, xyz: [0.85, 0, 0.8]}, {t: 1.0, xyz: [0.85, 0.1, 0.8]}]", "obstacles[0].waypoints[1].t"),
        ("[{t: 0.0, xyz: [0.85, 0, 0.8]}]", "obstacles[0].waypoints[0].t"),
        ("[{t: 1.0, xyz: [0.85, 0.8]}]", "obstacles[0].waypoints[0].xyz"),
        ("[{t: 1.0, xyz: [0.85, 0, 0.8], rpy_deg: [0, 0, 0, 0]}]", "obstacles[0].waypoints[0].rpy_deg"),
    ],
)
def test_a_malformed_waypoint_is_a_one_line_error_naming_its_field(waypoints, field):
    yaml = _crossing_yaml(
        f"obstacles:\n  - {{id: arm, model: package://sct_drake_models/objects/forearm.sdf, pose: {{xyz: [0.85, -0.9, 0.8]}}, "
        f"waypoints: {waypoints}}}\n"
    )
    with pytest.raises(ScenarioError) as error:
        load_scenario_from_string(yaml, source="crossing.yaml")
    assert field in str(error.value) and "\n" not in str(error.value)


def test_an_obstacle_id_shared_with_an_object_or_a_missing_model_is_an_error_naming_the_field():
    for obstacle, field in (
        ("{id: mug, model: package://sct_drake_models/objects/forearm.sdf}", "obstacles[0].id"),
        ("{id: arm, model: package://sct_drake_models/objects/no_such.sdf}", "obstacles[0].model"),
    ):
        with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
            load_scenario_from_string(_crossing_yaml(f"obstacles:\n  - {obstacle}\n"), source="crossing.yaml")


@pytest.fixture(scope="module")
def crossing():
    return make_posture_hold_diagram(load_scenario("mug_table_crossing"))


def _driver_inputs(built, displacement):
    plant = built.handles.plant
    driver = ObstacleDriver(built.handles)
    context = driver.CreateDefaultContext()
    context.SetTime(0.0)
    body = plant.GetBodyIndices(built.handles.obstacles["forearm"])[0]
    X_desired = driver.trajectory("forearm").pose(0.0)
    poses = [RigidTransform() for _ in range(plant.num_bodies())]
    poses[int(body)] = RigidTransform(X_desired.rotation(), X_desired.translation() + np.asarray(displacement))
    driver.GetInputPort("body_poses").FixValue(context, poses)
    velocities = [SpatialVelocity.Zero() for _ in range(plant.num_bodies())]
    w, v = driver.trajectory("forearm").velocity(0.0)
    velocities[int(body)] = SpatialVelocity(w=w, v=v)  # moving with its trajectory (0.1 m/s)
    driver.GetInputPort("body_spatial_velocities").FixValue(context, velocities)
    return driver.GetOutputPort("spatial_forces").Eval(context)[0].F_Bq_W


def test_the_driver_pushes_nothing_on_its_trajectory_and_pulls_a_displaced_obstacle_back(crossing):
    at_rest = _driver_inputs(crossing, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(at_rest.translational(), 0.0, atol=1e-9)
    np.testing.assert_allclose(at_rest.rotational(), 0.0, atol=1e-9)
    pushed = _driver_inputs(crossing, [0.0, 0.0, 0.01]).translational()
    assert pushed[2] < 0.0 and abs(pushed[0]) < 1e-9 and abs(pushed[1]) < 1e-9


def test_the_obstacle_follows_its_waypoints_in_the_simulation_within_a_millimetre(crossing):
    plant = crossing.handles.plant
    simulator = Simulator(crossing.diagram)
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    body = plant.get_body(plant.GetBodyIndices(crossing.handles.obstacles["forearm"])[0])
    trajectory = crossing.diagram.GetSubsystemByName("obstacle_driver").trajectory("forearm")
    errors = []
    for t in np.arange(0.1, 2.01, 0.1):
        simulator.AdvanceTo(t)
        errors.append(np.linalg.norm(plant.EvalBodyPoseInWorld(context, body).translation() - trajectory.pose(t).translation()))
    assert max(errors) < 1e-3
    assert plant.EvalBodyPoseInWorld(context, body).translation()[1] > trajectory.pose(0.0).translation()[1] + 0.15
