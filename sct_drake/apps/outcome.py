"""What a run's end says about its task: the contacts of the robot that were not expected, the
grasp (how far the fingers closed, how hard they pressed), whether the template's criterion was met,
and in words why not."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import PrismaticJoint

from sct_drake.control.gains import held_still
from sct_drake.scene.plant import model_frame

#: A lift is a grasp only if every finger closed on the object: moved at least this fraction of
#: the way from open to closed (an object wedged in the open hand moves no finger) ...
MIN_GRASP_CLOSURE = 0.05
#: ... and the fingers pressed on it, while it was held up, with a mean normal force of at least
#: this many times its weight (friction carries it only if they squeeze).
MIN_GRASP_FORCE_PER_WEIGHT = 1.0


def object_height(plant, context, instance) -> float:
    return float(model_frame(plant, instance).CalcPoseInWorld(context).translation()[2])


def slide_joint(plant, instance):
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if isinstance(joint, PrismaticJoint):
            return joint
    return None


def contact_pairs(contact_results):
    """(body A, body B) of every point contact."""
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        yield info.bodyA_index(), info.bodyB_index()


def unexpected_contacts(handles, contact_results, allowed, *, ignore_self_collision: bool = False) -> list[str]:
    """Labels of contact pairs that involve the robot (with itself, the scene or the virtual walls)
    and are not ``allowed`` (the expected contacts of the hand with the grasped body); with
    ``ignore_self_collision`` the robot's contacts with itself are left out."""
    robot = handles.robot_bodies
    found = {
        f"{handles.body_label(a)} / {handles.body_label(b)}"
        for a, b in contact_pairs(contact_results)
        if (a in robot or b in robot) and frozenset((a, b)) not in allowed and not (ignore_self_collision and a in robot and b in robot)
    }
    return sorted(found)


def obstacle_contacts(handles, contact_results) -> list[str]:
    """Labels of the contact pairs of the robot with a moving obstacle (``sct_drake.scene.obstacles``)."""
    robot, obstacles = handles.robot_bodies, handles.obstacle_bodies
    return sorted(
        {
            f"{handles.body_label(a)} / {handles.body_label(b)}"
            for a, b in contact_pairs(contact_results)
            if (a in robot and b in obstacles) or (b in robot and a in obstacles)
        }
    )


def protected_contacts(handles, contact_results) -> list[str]:
    """Labels of the contact pairs of any robot body with the virtual walls or the wheelchair (the
    user's body and seat), which no mode may allow."""
    plant, robot = handles.plant, handles.robot_bodies
    protected = {body for instance in (handles.virtual_walls, handles.wheelchair) if instance is not None for body in plant.GetBodyIndices(instance)}
    return sorted(
        {
            f"{handles.body_label(a)} / {handles.body_label(b)}"
            for a, b in contact_pairs(contact_results)
            if (a in robot and b in protected) or (b in robot and a in protected)
        }
    )


def hand_normal_force(handles, contact_results, object_id: str) -> float:
    """The sum of the normal forces (N) of the point contacts between the hand and the object."""
    hand, target = handles.hand_bodies, handles.object_bodies(object_id)
    total = 0.0
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        if {a, b} & hand and {a, b} & target:
            total += abs(float(info.contact_force() @ info.point_pair().nhat_BA_W))
    return total


def grasp_closure(handles, plant_context) -> list[float | None]:
    """Per hand joint, the fraction of the way from ``hand_open`` to ``hand_closed`` it has moved
    (radians or metres alike), then per finger joint that ``<mimic>``s one (its open and closed
    positions those of the joint it follows, mapped by the mimic): a mimic whose constraint did
    not hold it did not close. A joint the hand holds still (``hand_open`` equal to
    ``hand_closed``, e.g. a distal phalanx kept straight) has no way to close: None."""
    q = handles.plant.GetPositions(plant_context)
    robot = handles.scenario.robot
    opened, closed = np.array(robot.hand_open, dtype=float), np.array(robot.hand_closed, dtype=float)
    positions = list(q[handles.hand_position_indices])
    for mimic in handles.hand_mimics:
        positions.append(q[mimic.joint.position_start()])
        opened = np.append(opened, mimic.multiplier * opened[mimic.leader] + mimic.offset)
        closed = np.append(closed, mimic.multiplier * closed[mimic.leader] + mimic.offset)
    held = held_still(opened, closed)
    span = np.where(held, 1.0, closed - opened)
    return [None if still else float(v) for v, still in zip((np.array(positions) - opened) / span, held)]


def grasp_is_real(closure: list[float | None], normal_force: float, weight: float) -> bool:
    """Whether the fingers closed on the object (every one moved at least MIN_GRASP_CLOSURE of the
    way) and squeezed it (a mean normal force of at least MIN_GRASP_FORCE_PER_WEIGHT times its
    weight): an object wedged in an open hand, or resting on a finger, is no grasp. A joint held
    still (closure None, :func:`grasp_closure`) is not judged."""
    return all(c >= MIN_GRASP_CLOSURE for c in closure if c is not None) and normal_force >= MIN_GRASP_FORCE_PER_WEIGHT * weight


def lift_succeeded(lift_height: float, height_m: float, closure: list[float | None], normal_force: float, weight: float) -> bool:
    """A lift task's success: the object stayed at least ``height_m`` up and the grasp was real
    (:func:`grasp_is_real`): an object carried wedged in an open hand is no success."""
    return bool(lift_height >= height_m and grasp_is_real(closure, normal_force, weight))


def hand_touches(handles, contact_results, object_id: str) -> bool:
    hand, target = handles.hand_bodies, handles.object_bodies(object_id)
    return any({a, b} & hand and {a, b} & target for a, b in contact_pairs(contact_results))


def failure_reason(*, activated: bool, details: dict, grasp: dict | None, spec: dict) -> dict:
    """Why a run whose task did not succeed failed, in ``check``'s reason format (``kind``,
    ``detail``, ``bodies``): ``collision``, ``never_activated``, ``stuck``, ``no_grasp``,
    ``object_dropped``, ``drawer_not_opened`` or ``hand_not_released``. (A refused activation
    carries the planner's own reason instead.)"""
    collision = details.get("collision")
    if collision:
        bodies = sorted({body.strip() for pair in collision["pairs"] for body in pair.split(" / ")})
        return {"kind": "collision", "detail": f"the robot touched {'; '.join(collision['pairs'])} at {collision['time_s']:.2f} s", "bodies": bodies}
    if not activated:
        return {"kind": "never_activated", "detail": "no SCT became active: the hand never came within the task's activation distance", "bodies": []}
    if not details.get("completed"):
        rest = f" (at rest from {details['at_rest_s']:.1f} s)" if details.get("at_rest_s") is not None else ""
        return {"kind": "stuck", "detail": f"the SCT ended in '{details.get('stuck_in')}' short of its goal{rest}", "bodies": []}
    if spec["kind"] == "lift" and grasp is not None:
        closure = [c for c in grasp["closure"] if c is not None]
        if not details.get("grasped"):
            return {
                "kind": "no_grasp",
                "detail": f"the SCT completed but the hand held nothing: fingers closed {max(0.0, min(closure, default=0.0)):.0%} at least (a grasp needs "
                f"{MIN_GRASP_CLOSURE:.0%}), pressing {grasp['normal_force_N']:.1f} N on a {grasp['object_weight_N']:.1f} N object "
                f"(a grasp needs {MIN_GRASP_FORCE_PER_WEIGHT:g} times its weight)",
                "bodies": [],
            }
        return {
            "kind": "object_dropped",
            "detail": f"the object was held but stayed only {details.get('lift_height_m', 0.0) * 100:.1f} cm up (the template asks "
            f"{spec['height_m'] * 100:.0f} cm for {spec['hold_s']:g} s)",
            "bodies": [],
        }
    if spec["kind"] == "open":
        if details.get("drawer_opening_m", 0.0) < spec["distance_m"]:
            return {
                "kind": "drawer_not_opened",
                "detail": f"the drawer opened {details.get('drawer_opening_m', 0.0) * 100:.1f} cm of the {spec['distance_m'] * 100:.0f} cm asked",
                "bodies": [],
            }
        return {"kind": "hand_not_released", "detail": "the drawer opened but the hand did not let go of its handle", "bodies": []}
    return {"kind": "stuck", "detail": "the task's criterion was not met", "bodies": []}
