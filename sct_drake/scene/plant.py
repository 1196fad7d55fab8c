"""Builds the MultibodyPlant + SceneGraph of a scenario, for simulation and for planning.

One function, :func:`populate_plant`, adds the robot, the wheelchair, the virtual walls and the
objects of a :class:`~sct_drake.scene.scenario.Scenario` to a plant, so the simulation plant
(:func:`add_scene`), the planner's plant (``sct_drake.planning.model.PlanningModel``) and the
controller's robot-only plant (:func:`make_control_plant`) can never drift apart in geometry.
Collision filters and expected contacts: docs/design-notes.md.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, Frame, Joint, ModelInstanceIndex, PrismaticJoint
from pydrake.systems.framework import Context, DiagramBuilder

from sct_drake.scene.actuators import (
    HandMimic,
    actuator_of,
    add_missing_actuators,
    drop_uncommanded_actuators,
    hand_mimics,
    passive_joints,
    set_rotor_inertias,
)
from sct_drake.scene.meshes import loadable_model
from sct_drake.scene.obstacles import add_obstacles
from sct_drake.scene.parser_warnings import say_once
from sct_drake.scene.scenario import MODELS_DIR, Scenario, ScenarioError, package_dirs, resolve_model_path


@dataclass
class SceneHandles:
    """What :func:`populate_plant` added, looked up once by the names of the scenario."""

    plant: MultibodyPlant
    scenario: Scenario
    robot: ModelInstanceIndex
    arm_joints: list[Joint]
    hand_joints: list[Joint]
    end_effector_frame: Frame  # the tool centre point (robot.end_effector_offset applied)
    objects: dict[str, ModelInstanceIndex]
    wheelchair: ModelInstanceIndex | None = None
    virtual_walls: ModelInstanceIndex | None = None
    #: The moving obstacles (``sct_drake.scene.obstacles``), by id.
    obstacles: dict[str, ModelInstanceIndex] = field(default_factory=dict)
    arm_position_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    arm_velocity_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    hand_position_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    hand_velocity_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: Roles of the robot's joints (robot.shoulder_joint, wrist_joints, mount_joints).
    shoulder_joint: Joint | None = None
    wrist_joints: list[Joint] = field(default_factory=list)
    mount_joints: list[Joint] = field(default_factory=list)
    #: Finger joints that ``<mimic>`` a hand joint (not commanded; they follow it).
    hand_mimics: list[HandMimic] = field(default_factory=list)
    #: The robot's other movable joints: no actuator, no command (``sct_drake.scene.actuators``).
    passive_joints: list[Joint] = field(default_factory=list)

    @functools.cached_property
    def model_frames(self) -> dict[str, Frame]:
        """``{id: model frame}`` of the objects, then the moving obstacles (:func:`model_frame`;
        looked up once: the state machine and its re-checks locate them every update)."""
        instances = list(self.objects.items()) + list(self.obstacles.items())
        return {name: model_frame(self.plant, instance) for name, instance in instances}

    @property
    def robot_bodies(self) -> set[BodyIndex]:
        return set(self.plant.GetBodyIndices(self.robot))

    @property
    def hand_bodies(self) -> set[BodyIndex]:
        """The body of the end-effector frame and every body a hand joint (or a joint that
        mimics one) moves: its child and the bodies outboard of it (a distal phalanx, a pad)."""
        joints = [joint.index() for joint in self.hand_joints + [mimic.joint for mimic in self.hand_mimics]]
        moved = self.plant.GetBodiesKinematicallyAffectedBy(joints) if joints else []
        return {self.end_effector_frame.body().index(), *moved}

    @property
    def obstacle_bodies(self) -> set[BodyIndex]:
        """The bodies of the moving obstacles (``sct_drake.scene.obstacles``)."""
        return {body for instance in self.obstacles.values() for body in self.plant.GetBodyIndices(instance)}

    def object_bodies(self, object_id: str) -> set[BodyIndex]:
        return set(self.plant.GetBodyIndices(self.objects[object_id]))

    def expected_contacts(self, object_id: str, frame_name: str | None = None) -> frozenset[frozenset[BodyIndex]]:
        """Body pairs (hand body, object body) that may touch while grasping ``object_id``.

        With ``frame_name`` (the task's object frame) only the body carrying that frame is the
        grasped body (the drawer, not its cabinet); otherwise every body of the object.
        """
        if frame_name is None:
            bodies = self.object_bodies(object_id)
        else:
            bodies = {self.plant.GetFrameByName(frame_name, self.objects[object_id]).body().index()}
        return frozenset(frozenset((hand, body)) for hand in self.hand_bodies for body in bodies)

    def body_label(self, body_index: BodyIndex) -> str:
        """``model_instance::body`` (e.g. ``shelf::sideboard``), for reasons and reports."""
        body = self.plant.get_body(body_index)
        return f"{self.plant.GetModelInstanceName(body.model_instance())}::{body.name()}"

    def frame_pose(self, plant_context: Context, object_id: str, frame_name: str):
        """World pose of frame ``frame_name`` of object ``object_id`` (raises ScenarioError)."""
        instance = self.objects.get(object_id)
        if instance is None:
            raise ScenarioError(f"{self.scenario.source}: no object with id '{object_id}'")
        if not self.plant.HasFrameNamed(frame_name, instance):
            raise ScenarioError(f"{self.scenario.source}: object '{object_id}' has no frame '{frame_name}'")
        return self.plant.GetFrameByName(frame_name, instance).CalcPoseInWorld(plant_context)

    def arm_position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lower = self.plant.GetPositionLowerLimits()[self.arm_position_indices]
        upper = self.plant.GetPositionUpperLimits()[self.arm_position_indices]
        return lower, upper

    def arm_velocity_limits(self) -> np.ndarray:
        return self.plant.GetVelocityUpperLimits()[self.arm_velocity_indices]

    def arm_effort_limits(self) -> np.ndarray:
        return np.array([actuator_of(self.plant, joint).effort_limit() for joint in self.arm_joints])

    def start_positions(self) -> np.ndarray:
        """The plant's full position vector with the scenario's start configuration and open hand."""
        return self.plant.GetDefaultPositions()

    def set_arm_positions(self, plant_context: Context, q_arm: np.ndarray) -> None:
        q = self.plant.GetPositions(plant_context)
        q[self.arm_position_indices] = q_arm
        self.plant.SetPositions(plant_context, q)

    def arm_positions(self, plant_context: Context) -> np.ndarray:
        return self.plant.GetPositions(plant_context)[self.arm_position_indices]


def make_parser(plant: MultibodyPlant, parser: Parser | None = None) -> Parser:
    say_once()  # a model's parser warnings once per process, not once per parse
    parser = parser or Parser(plant)
    if not parser.package_map().Contains("sct_drake_models"):
        parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    return parser


#: An SDF's ``<uri>`` that resolves without the file's own folder (a package, an absolute path).
_SELF_CONTAINED_URI = re.compile(r"^\s*(package://|/|file:///)")


def _parse(parser: Parser, path) -> list[ModelInstanceIndex]:
    """``parser.AddModels(path)``, an SDF whose every ``<uri>`` resolves without the file's folder
    parsed from its text: the same models (the same XML), some 30 ms less per file (libsdformat
    builds its whole element specification for every file it reads, not for text)."""
    path = Path(path)
    if path.suffix.lower() == ".sdf":
        text = path.read_text()
        if all(_SELF_CONTAINED_URI.match(uri) for uri in re.findall(r"<uri>(.*?)</uri>", text, flags=re.DOTALL)):
            return parser.AddModelsFromString(text, "sdf")
    return parser.AddModels(str(path))


def _add_model(
    parser: Parser,
    uri: str,
    *,
    source: str,
    field_name: str,
    packages: dict,
    name: str | None = None,
    collision_filters: list[list[str]] = (),
    cut_at: tuple | None = None,
) -> ModelInstanceIndex:
    """Adds one model (``packages``: :func:`~sct_drake.scene.scenario.package_dirs` of the scenario;
    ``collision_filters``: the robot's ``robot.collision_filters``). With ``name`` (an object's or
    an obstacle's id) the model instance is named ``name``, whatever the file calls its model, so
    one file can be loaded for several objects; a ``name`` that another model instance already has
    (the robot's, the wheelchair's) is a :class:`ScenarioError` naming the id field."""
    original = resolve_model_path(uri, source=source, field_name=field_name, packages=packages)
    # STL/DAE meshes converted once, a vendor URDF's world link and duplicate transmissions dropped
    path = loadable_model(original, packages, collision_filters=collision_filters, scenario_source=source, cut_at=cut_at)
    plant = parser.plant()
    if name is not None and plant.HasModelInstanceNamed(name):
        field_id = field_name.rsplit(".", 1)[0] + ".id"
        raise ScenarioError(
            f"{source}: field '{field_id}': '{name}' is already the name of a model instance of the scene "
            f"(the robot's, the wheelchair's or the virtual walls'); choose another id"
        )
    renaming = parser.GetAutoRenaming()
    parser.SetAutoRenaming(name is not None)  # the file's model name may be taken (by an object of the same file)
    try:
        instances = _parse(parser, path)
    except Exception as error:  # Drake's parser reports problems as RuntimeError
        message = " ".join(str(error).split())
        copy = f" (its lines as in the cached copy {path})" if path != original else ""
        raise ScenarioError(f"{original}: cannot parse model{copy}: {message}") from None
    finally:
        parser.SetAutoRenaming(renaming)
    if len(instances) != 1:
        raise ScenarioError(f"{original}: expected one model, found {len(instances)}")
    if name is not None:
        plant.RenameModelInstance(instances[0], name)
    return instances[0]


def model_frame(plant: MultibodyPlant, instance: ModelInstanceIndex) -> Frame:
    """The frame a model is placed and located by: an SDF model's ``__model__`` frame, or, for a
    URDF (which has none), its root link's frame (the link that no joint within the model moves;
    the joints that attach it to the world, a weld or a free body's, do not count)."""
    if plant.HasFrameNamed("__model__", instance):
        return plant.GetFrameByName("__model__", instance)
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    children = {joint.child_body().index() for joint in joints if joint.parent_body().model_instance() == instance}
    roots = [index for index in plant.GetBodyIndices(instance) if index not in children]
    if not roots:
        raise ScenarioError(f"model '{plant.GetModelInstanceName(instance)}' has no root link")
    return plant.get_body(roots[0]).body_frame()


def _frame(plant: MultibodyPlant, name: str, instance: ModelInstanceIndex, *, source: str, field_name: str) -> Frame:
    if not plant.HasFrameNamed(name, instance):
        raise ScenarioError(f"{source}: field '{field_name}': no frame '{name}' in model '{plant.GetModelInstanceName(instance)}'")
    return plant.GetFrameByName(name, instance)


def _joints(plant: MultibodyPlant, names: list[str], instance: ModelInstanceIndex, *, source: str, field_name: str) -> list[Joint]:
    joints = []
    for index, name in enumerate(names):
        if not plant.HasJointNamed(name, instance):
            raise ScenarioError(f"{source}: field '{field_name}[{index}]': no joint '{name}' in the robot model")
        joints.append(plant.GetJointByName(name, instance))
    return joints


def populate_plant(plant: MultibodyPlant, scenario: Scenario, *, parser: Parser | None = None, include_objects: bool = True) -> SceneHandles:
    """Adds the scenario's models to ``plant`` and finalizes it.

    With ``include_objects=False`` only the wheelchair and the robot are added (the controller's
    model). Raises :class:`ScenarioError` naming the field for unknown joints or frames and for a
    start configuration outside the joint limits.
    """
    source = scenario.source
    parser = make_parser(plant, parser)
    robot_spec = scenario.robot
    packages = package_dirs(scenario)
    for name, directory in packages.items():
        if name != "sct_drake_models" and not parser.package_map().Contains(name):
            xml = directory / "package.xml"
            if xml.is_file():
                parser.package_map().AddPackageXml(str(xml))
            else:
                parser.package_map().Add(name, str(directory))

    wheelchair = None
    if scenario.wheelchair_model:
        wheelchair = _add_model(parser, scenario.wheelchair_model, source=source, field_name="wheelchair_model", packages=packages)
        plant.WeldFrames(plant.world_frame(), model_frame(plant, wheelchair))
    walls = None
    if scenario.virtual_walls and include_objects:
        walls = _add_model(parser, scenario.virtual_walls_model, source=source, field_name="virtual_walls_model", packages=packages)
        plant.WeldFrames(plant.world_frame(), model_frame(plant, walls))

    robot = _add_model(
        parser,
        robot_spec.model,
        source=source,
        field_name="robot.model",
        packages=packages,
        collision_filters=robot_spec.collision_filters,
        cut_at=(robot_spec.base_frame, tuple(robot_spec.arm_joints)),  # one arm of a whole robot
    )
    base = _frame(plant, robot_spec.base_frame, robot, source=source, field_name="robot.base_frame")
    if robot_spec.mount_frame == "world":
        mount = plant.world_frame()
    else:
        instance_name, _, frame_name = robot_spec.mount_frame.partition("::")
        if not frame_name or not plant.HasModelInstanceNamed(instance_name):
            raise ScenarioError(f"{source}: field 'robot.mount_frame': '{robot_spec.mount_frame}' is not 'model::frame' of a loaded model")
        mount = _frame(plant, frame_name, plant.GetModelInstanceByName(instance_name), source=source, field_name="robot.mount_frame")
    plant.WeldFrames(mount, base, robot_spec.mount_pose.to_rigid_transform())

    arm_joints = _joints(plant, robot_spec.arm_joints, robot, source=source, field_name="robot.arm_joints")
    hand_joints = _joints(plant, robot_spec.hand_joints, robot, source=source, field_name="robot.hand_joints")
    end_effector = _frame(plant, robot_spec.end_effector_frame, robot, source=source, field_name="robot.end_effector_frame")
    X_tcp = robot_spec.end_effector_offset.to_rigid_transform()
    if not X_tcp.IsExactlyIdentity():
        end_effector = plant.AddFrame(FixedOffsetFrame(f"{end_effector.name()}_tool_centre_point", end_effector, X_tcp))
    roles = {}
    for field_name, names in (
        ("robot.shoulder_joint", [robot_spec.shoulder_joint] if robot_spec.shoulder_joint else []),
        ("robot.wrist_joints", robot_spec.wrist_joints),
        ("robot.mount_joints", robot_spec.mount_joints),
    ):
        joints = _joints(plant, names, robot, source=source, field_name=field_name)
        for joint in joints:
            if joint.name() not in robot_spec.arm_joints:
                raise ScenarioError(f"{source}: field '{field_name}': joint '{joint.name()}' is not one of robot.arm_joints")
        roles[field_name] = joints
    model_path = resolve_model_path(robot_spec.model, source=source, field_name="robot.model", packages=packages)
    mimics = hand_mimics(plant, robot, hand_joints, model_path, source=source)
    add_missing_actuators(plant, arm_joints + hand_joints, model_path, source=source)
    drop_uncommanded_actuators(plant, robot, arm_joints + hand_joints)  # any other joint is passive
    set_rotor_inertias(plant, robot, robot_spec.rotor_inertia, source=source)

    for field_name, joints, values in (
        ("robot.start_configuration", arm_joints, robot_spec.start_configuration),
        ("robot.hand_open", hand_joints, robot_spec.hand_open),
        ("robot.hand_closed", hand_joints, robot_spec.hand_closed),
    ):
        for index, (joint, value) in enumerate(zip(joints, values)):
            if joint.num_positions() != 1:
                raise ScenarioError(f"{source}: field '{field_name}[{index}]': joint '{joint.name()}' is not a 1-DOF joint")
            lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
            if not lower <= value <= upper:
                unit = "m" if isinstance(joint, PrismaticJoint) else "rad"
                raise ScenarioError(
                    f"{source}: field '{field_name}[{index}]': {value:.4g} {unit} is outside the limits "
                    f"[{lower:.4g}, {upper:.4g}] of joint '{joint.name()}'"
                )
    for joint, value in zip(arm_joints, robot_spec.start_configuration):
        joint.set_default_positions([value])
    if not robot_spec.start_configuration:  # a start_pose still to be solved: start at the joints' centres
        for joint in arm_joints:
            lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
            joint.set_default_positions([0.5 * (lower + upper) if np.isfinite(lower + upper) else 0.0])
    for joint, value in zip(hand_joints, robot_spec.hand_open):
        joint.set_default_positions([value])
    for mimic in mimics:  # where the coupler constraint holds them
        mimic.joint.set_default_positions([mimic.multiplier * robot_spec.hand_open[mimic.leader] + mimic.offset])

    objects: dict[str, ModelInstanceIndex] = {}
    if include_objects:
        for index, item in enumerate(scenario.objects):
            instance = _add_model(parser, item.model, source=source, field_name=f"objects[{index}].model", packages=packages, name=item.id)
            X_WO = item.pose.to_rigid_transform()
            if item.fixed:
                plant.WeldFrames(plant.world_frame(), model_frame(plant, instance), X_WO)
            else:
                bodies = plant.GetBodyIndices(instance)
                if len(bodies) != 1:
                    raise ScenarioError(f"{source}: field 'objects[{index}].fixed': a free object must have one body, '{item.id}' has {len(bodies)}")
                body = plant.get_body(bodies[0])
                # The model frame of a one-link model is its link frame.
                plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
            objects[item.id] = instance
    obstacles = (
        add_obstacles(
            plant, scenario, lambda uri, field_name, name: _add_model(parser, uri, source=source, field_name=field_name, packages=packages, name=name)
        )
        if include_objects
        else {}
    )

    try:
        plant.Finalize()
    except RuntimeError as error:  # a loop: the model attaches itself, or base_frame is not its root link
        first = " ".join(str(error).split())
        hint = (
            (f" (is robot.base_frame '{robot_spec.base_frame}' the robot model's root link, and does the model attach no link to the world itself?)")
            if "loop" in first
            else ""
        )
        raise ScenarioError(f"{source}: the plant cannot be built: {first[:200]}{hint}") from None
    handles = SceneHandles(
        plant=plant,
        scenario=scenario,
        robot=robot,
        arm_joints=arm_joints,
        hand_joints=hand_joints,
        end_effector_frame=end_effector,
        objects=objects,
        wheelchair=wheelchair,
        virtual_walls=walls,
        obstacles=obstacles,
        arm_position_indices=np.array([j.position_start() for j in arm_joints], dtype=int),
        arm_velocity_indices=np.array([j.velocity_start() for j in arm_joints], dtype=int),
        hand_position_indices=np.array([j.position_start() for j in hand_joints], dtype=int),
        hand_velocity_indices=np.array([j.velocity_start() for j in hand_joints], dtype=int),
        shoulder_joint=(roles["robot.shoulder_joint"] or arm_joints)[0],
        wrist_joints=roles["robot.wrist_joints"],
        mount_joints=roles["robot.mount_joints"],
        hand_mimics=mimics,
        passive_joints=passive_joints(plant, robot, arm_joints + hand_joints, [mimic.joint for mimic in mimics]),
    )
    for joint in arm_joints + hand_joints:
        actuator_of(plant, joint)  # every commanded joint must be actuated
    return handles


def add_scene(builder: DiagramBuilder, scenario: Scenario) -> tuple[SceneHandles, SceneGraph]:
    """Adds the simulation plant and scene graph of ``scenario`` to ``builder``."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    plant.set_name("plant")
    handles = populate_plant(plant, scenario)
    return handles, scene_graph


def make_control_plant(scenario: Scenario) -> SceneHandles:
    """The robot on its wheelchair, no objects and no walls: the controller's dynamics model."""
    plant = MultibodyPlant(time_step=0.0)
    return populate_plant(plant, scenario, include_objects=False)
