"""The planner's own plant, scene graph and context (paper sec. V: checks "in a separate plant context").

Built from the same scenario by the same :func:`~sct_drake.scene.plant.populate_plant` as the simulation,
so its geometry cannot drift from the simulation's. Collision queries run on its one context; only
pairs involving the robot are kinematic limitations, so the pairs among other bodies are filtered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.planning import RobotDiagram, RobotDiagramBuilder

from sct_drake.scene.plant import make_parser, populate_plant
from sct_drake.scene.scenario import Scenario, ScenarioError
from sct_drake.scene.tasks import tasks_for_scenario


@dataclass
class Contact:
    """A penetrating pair found by a collision query."""

    body_a: BodyIndex
    body_b: BodyIndex
    depth: float


class PlanningModel:
    """The planner's own plant, scene graph and context, built from the same scenario.

    The simulation's context is never touched: callers copy the current configuration (and the
    object poses) into :attr:`plant_context` with :meth:`set_positions`. Query objects are
    evaluated from this one context; nothing is rebuilt per query.
    """

    def __init__(self, scenario: Scenario):
        robot_builder = RobotDiagramBuilder(time_step=0.0)
        self.handles = populate_plant(robot_builder.plant(), scenario, parser=make_parser(robot_builder.plant(), robot_builder.parser()))
        self.diagram: RobotDiagram = robot_builder.Build()
        self.plant: MultibodyPlant = self.diagram.plant()
        self.scene_graph: SceneGraph = self.diagram.scene_graph()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph_context = self.scene_graph.GetMyMutableContextFromRoot(self.context)
        self._query_port = self.scene_graph.get_query_output_port()
        inspector = self.scene_graph.model_inspector()
        self._body_of_geometry = {}
        robot_geometries, other_geometries = [], []
        for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            self._body_of_geometry[geometry_id] = body.index()
            (robot_geometries if body.model_instance() == self.handles.robot else other_geometries).append(geometry_id)
        self.robot_geometry_ids = robot_geometries
        # Only collisions of the robot are kinematic limitations; skip the other pairs.
        self.scene_graph.collision_filter_manager(self.scene_graph_context).Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(other_geometries))
        )

    def check_start(self) -> None:
        """Raises ScenarioError naming the deepest pair when the robot's start configuration (the
        plant's defaults) touches the scene, the walls or itself, unless the scenario sets
        ``allow_start_in_collision``: a planner would refuse every task from there, and a user
        should learn that from the scenario, not from every check."""
        if self.scenario.allow_start_in_collision:
            return
        q = self.plant.GetPositions(self.plant_context).copy()
        self.set_positions(self.plant.GetDefaultPositions())
        contacts = self.robot_contacts()
        self.set_positions(q)
        if contacts:
            deepest = max(contacts, key=lambda c: c.depth)
            label = self.handles.body_label
            raise ScenarioError(
                f"{self.scenario.source}: field 'robot.start_configuration': the robot starts in collision: "
                f"{label(deepest.body_a)} penetrates {label(deepest.body_b)} by {deepest.depth * 1000:.1f} mm "
                f"(set allow_start_in_collision: true to accept it{self.self_collision_hint(deepest)})"
            )

    def self_collision_hint(self, contact: Contact) -> str:
        """For a pair of two robot links: how a scenario filters it (links of a vendor's model
        that overlap by design); else empty."""
        plant, robot = self.plant, self.handles.robot
        a, b = plant.get_body(contact.body_a), plant.get_body(contact.body_b)
        if a.model_instance() != robot or b.model_instance() != robot:
            return ""
        return f"; if these links overlap by design, add [{a.name()}, {b.name()}] to robot.collision_filters"

    @property
    def scenario(self) -> Scenario:
        return self.handles.scenario

    def set_positions(self, q: np.ndarray) -> None:
        self.plant.SetPositions(self.plant_context, q)

    def tasks(self):
        """The scenario's tasks (``sct_drake.scene.tasks.Task`` by object id), placed at the objects'
        poses in the planning context."""
        return tasks_for_scenario(self.scenario, lambda object_id, frame: self.handles.frame_pose(self.plant_context, object_id, frame))

    def query_object(self):
        return self._query_port.Eval(self.scene_graph_context)

    def robot_near_misses(
        self, clearance: float, *, exclude: set[BodyIndex] = frozenset(), exempt: frozenset[frozenset[BodyIndex]] = frozenset()
    ) -> list[Contact]:
        """Pairs of the robot closer than ``clearance`` (depth = clearance - distance), except
        pairs with a body in ``exclude`` and the pairs in ``exempt``."""
        contacts = []
        for pair in self.query_object().ComputeSignedDistancePairwiseClosestPoints(clearance):
            body_a = self._body_of_geometry[pair.id_A]
            body_b = self._body_of_geometry[pair.id_B]
            if body_a in exclude or body_b in exclude or pair.distance >= clearance or frozenset((body_a, body_b)) in exempt:
                continue
            contacts.append(Contact(body_a, body_b, clearance - pair.distance))
        return contacts

    def robot_contacts(self, *, ignore: frozenset[frozenset[BodyIndex]] = frozenset()) -> list[Contact]:
        """Penetrating pairs of the robot with itself, the scene and the walls, less ``ignore``."""
        query = self.query_object()
        if not query.HasCollisions():
            return []
        contacts = []
        for pair in query.ComputePointPairPenetration():
            body_a = self._body_of_geometry[pair.id_A]
            body_b = self._body_of_geometry[pair.id_B]
            if frozenset((body_a, body_b)) in ignore:
                continue
            contacts.append(Contact(body_a, body_b, pair.depth))
        return contacts
