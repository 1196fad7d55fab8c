"""The robot's actuators as the scenario commands them: one per arm and hand joint, none elsewhere.

A vendor's URDF decides which joints carry a ``<transmission>``; the scenario decides which are
commanded (``robot.arm_joints``, ``robot.hand_joints``). :func:`add_missing_actuators` gives a
commanded joint without one an actuator with the joint's ``<limit effort>``; :func:`hand_mimics`
removes the actuator of a finger that ``<mimic>``s a hand joint (a coupler constraint moves it);
:func:`drop_uncommanded_actuators` removes the actuator of every other joint the scenario does not
command, such as a hand's distal finger joints: such a joint is passive, as an unlisted joint
without a transmission already is (``sct-drake model`` lists them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Joint, ModelInstanceIndex

from sct_drake.scene.paths import ScenarioError


@dataclass
class HandMimic:
    """A finger joint that follows a hand joint (URDF ``<mimic>``): ``q = multiplier * q_leader +
    offset``, held by a coupler constraint of the plant; it has no command of its own."""

    joint: Joint
    #: The index of the joint it follows in ``SceneHandles.hand_joints``.
    leader: int
    multiplier: float = 1.0
    offset: float = 0.0


def actuator_of(plant: MultibodyPlant, joint: Joint):
    """The actuator of ``joint`` (the first, :func:`_actuators_of`); an error naming the joint if it has none."""
    actuators = _actuators_of(plant, joint)
    if not actuators:
        raise ScenarioError(f"joint '{joint.name()}' has no actuator")
    return actuators[0]


def actuator_effort_limit(plant: MultibodyPlant, joint: Joint) -> float:
    """The effort limit of the actuator of ``joint`` (Nm for a revolute joint, N for a prismatic one)."""
    return float(actuator_of(plant, joint).effort_limit())


def _joint_elements(path) -> list:
    """The ``<joint>`` elements of a URDF or SDF model file (none if it cannot be read as XML:
    the parser reports such a file)."""
    from xml.etree import ElementTree

    try:
        return list(ElementTree.parse(path).getroot().iter("joint"))
    except (ElementTree.ParseError, OSError):
        return []


def _actuators_of(plant: MultibodyPlant, joint: Joint) -> list:
    """The actuators on ``joint``, also before ``Finalize`` (the plant's whole list: its lookup per
    model instance works only once the plant is finalized)."""
    actuators = (plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices())
    return [actuator for actuator in actuators if actuator.joint().index() == joint.index()]


def _mimics_in_model(path) -> dict[str, tuple[str, float, float]]:
    """``{joint: (the joint it mimics, multiplier, offset)}`` of the URDF's ``<mimic>`` elements
    (none of a ``fixed`` joint: the cached copy drops those, ``sct_drake.scene.vendor_urdf``)."""
    return mimics_of(_joint_elements(path))


def mimics_of(joint_elements) -> dict[str, tuple[str, float, float]]:
    """:func:`_mimics_in_model` of parsed ``<joint>`` elements (ValueError on a bad number)."""
    mimics = {}
    for joint in joint_elements:
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") and joint.get("type") != "fixed":
            mimics[joint.get("name")] = (mimic.get("joint"), float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
    return mimics


def hand_mimics(plant: MultibodyPlant, robot, hand_joints: list[Joint], model_path, *, source: str) -> list[HandMimic]:
    """The joints that mimic a hand joint; a hand joint that is itself a mimic is an error (list
    the joint it follows instead). A mimic's own actuator (a transmission on it) is removed: the
    coupler constraint moves it."""
    names = [joint.name() for joint in hand_joints]
    found = []
    for follower, (leader, multiplier, offset) in _mimics_in_model(model_path).items():
        if follower in names:
            raise ScenarioError(
                f"{source}: field 'robot.hand_joints[{names.index(follower)}]': joint '{follower}' mimics '{leader}' "
                f"(<mimic>): list '{leader}' only, '{follower}' follows it"
            )
        if leader in names and plant.HasJointNamed(follower, robot):
            joint = plant.GetJointByName(follower, robot)
            for actuator in _actuators_of(plant, joint):
                plant.RemoveJointActuator(actuator)
            found.append(HandMimic(joint, names.index(leader), multiplier, offset))
    return found


def _effort_limits_in_model(path) -> dict[str, float]:
    """``{joint name: effort limit}`` declared in a URDF (``<limit effort>``) or an SDF
    (``<axis><limit><effort>``) file, for joints that the model gives no actuator."""
    limits = {}
    for joint in _joint_elements(path):
        name = joint.get("name")
        urdf_limit = joint.find("limit")
        sdf_effort = joint.find("axis/limit/effort")
        if urdf_limit is not None and urdf_limit.get("effort") is not None:
            limits[name] = float(urdf_limit.get("effort"))
        elif sdf_effort is not None and sdf_effort.text:
            limits[name] = float(sdf_effort.text)
    return limits


def add_missing_actuators(plant: MultibodyPlant, joints: list[Joint], model_path, *, source: str) -> None:
    """An actuator, with the model's effort limit, on every commanded joint that has none."""
    actuated = {plant.get_joint_actuator(i).joint().index() for i in plant.GetJointActuatorIndices()}
    missing = [joint for joint in joints if joint.index() not in actuated]
    if not missing:
        return
    efforts = _effort_limits_in_model(model_path)
    for joint in missing:
        effort = efforts.get(joint.name())
        if effort is None or not np.isfinite(effort) or effort <= 0:
            raise ScenarioError(
                f"{source}: joint '{joint.name()}' of {model_path} has no actuator and no positive effort limit "
                f"(add <limit effort=...> or a <transmission>)"
            )
        plant.AddJointActuator(f"{joint.name()}_actuator", joint, effort)


def drop_uncommanded_actuators(plant: MultibodyPlant, robot: ModelInstanceIndex, commanded: list[Joint]) -> None:
    """Removes (before ``Finalize``) the actuators of the robot's joints that are not in
    ``commanded``: the controllers command the arm and the hand, and a joint neither drives has
    no torque (module docstring)."""
    keep = {joint.index() for joint in commanded}
    for index in list(plant.GetJointActuatorIndices()):  # (per model instance only once finalized)
        joint = plant.get_joint_actuator(index).joint()
        if joint.model_instance() == robot and joint.index() not in keep:
            plant.RemoveJointActuator(plant.get_joint_actuator(index))


def passive_joints(plant: MultibodyPlant, robot: ModelInstanceIndex, commanded: list[Joint], followers: list[Joint]) -> list[Joint]:
    """The robot's movable joints that are neither commanded nor mimics of a commanded one."""
    skip = {joint.index() for joint in commanded + followers}
    joints = (plant.get_joint(index) for index in plant.GetJointIndices(robot))
    return [joint for joint in joints if joint.num_velocities() > 0 and joint.index() not in skip]


def set_rotor_inertias(plant: MultibodyPlant, robot: ModelInstanceIndex, inertias: dict[str, float], *, source: str) -> None:
    """``robot.rotor_inertia``: each named joint's actuator gets the reflected inertia (gear ratio 1)."""
    for name, inertia in inertias.items():
        field_name = f"robot.rotor_inertia.{name}"
        if not plant.HasJointNamed(name, robot):
            raise ScenarioError(f"{source}: field '{field_name}': no joint '{name}' in the robot model")
        if not np.isfinite(inertia) or inertia < 0:
            raise ScenarioError(f"{source}: field '{field_name}' must be a finite inertia >= 0, got {inertia}")
        actuators = _actuators_of(plant, plant.GetJointByName(name, robot))
        if not actuators:
            raise ScenarioError(f"{source}: field '{field_name}': joint '{name}' is not commanded (list it in robot.arm_joints or robot.hand_joints)")
        actuators[0].set_default_rotor_inertia(float(inertia))
        actuators[0].set_default_gear_ratio(1.0)


#: A listed follower's value agrees with its leader's within this (rad or m).
MIMIC_TOLERANCE = 1e-3


def fold_mimic_followers(scenario):
    """``scenario`` with every listed hand joint that ``<mimic>``s another folded into it: dropped
    when its leader is listed too (its open and closed values must follow the leader's), or
    replaced by its leader (values converted, ``q_leader = (q - offset) / multiplier``) when the
    leader is not listed. A listing as a vendor's users write it (both Panda fingers) is then
    unambiguous; inconsistent values are a :class:`ScenarioError` naming the field."""
    import dataclasses

    from sct_drake.scene.paths import package_dirs, resolve_model_path

    robot = scenario.robot
    path = resolve_model_path(robot.model, source=scenario.source, field_name="robot.model", packages=package_dirs(scenario))
    mimics = _mimics_in_model(path) if path.suffix.lower() == ".urdf" else {}
    if not any(name in mimics for name in robot.hand_joints):
        return scenario
    names, opened, closed, squeeze = list(robot.hand_joints), list(robot.hand_open), list(robot.hand_closed), list(robot.hand_squeeze)
    speeds = list(robot.hand_speed)
    keep = []
    for index, name in enumerate(names):
        if name not in mimics:
            keep.append(index)
            continue
        leader, multiplier, offset = mimics[name]
        if leader in names:
            k = names.index(leader)
            for field_name, values in (("hand_open", opened), ("hand_closed", closed)):
                expected = multiplier * values[k] + offset
                if abs(values[index] - expected) > MIMIC_TOLERANCE:
                    raise ScenarioError(
                        f"{scenario.source}: field 'robot.{field_name}[{index}]': joint '{name}' mimics '{leader}' "
                        f"(q = {multiplier:g} q_{leader} + {offset:g}), so it is {expected:g}, not {values[index]:g}; list '{leader}' only"
                    )
            continue  # folded: the leader commands it
        if multiplier == 0:
            raise ScenarioError(f"{scenario.source}: field 'robot.hand_joints[{index}]': joint '{name}' mimics '{leader}' with multiplier 0")
        names[index] = leader
        opened[index] = (opened[index] - offset) / multiplier
        closed[index] = (closed[index] - offset) / multiplier
        if speeds:
            speeds[index] = speeds[index] / abs(multiplier)
        keep.append(index)
    folded = dataclasses.replace(
        robot,
        hand_joints=[names[i] for i in keep],
        hand_open=[opened[i] for i in keep],
        hand_closed=[closed[i] for i in keep],
        hand_squeeze=[squeeze[i] for i in keep],
        hand_speed=[speeds[i] for i in keep] if speeds else [],
    )
    copy = dataclasses.replace(scenario, robot=folded)
    copy.source = scenario.source
    return copy
