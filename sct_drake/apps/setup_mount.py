"""Where ``sct-drake setup`` puts an arm in a scene, and the scene for the arm.

``sct-drake setup --arm`` mounts an arm cut out of a whole robot against the scene's own mount:
the shoulder raised until its first link, turned through the first joint's range, is clear of the
body it is mounted on (a wheelchair's frame, wheels and post). ``--fit-reach`` moves the scene's
furniture and objects toward a shorter arm until its task is within reach, as this project's
JACO2 copies of the scenes are moved by hand.

``sct_drake.scene.arm_cut.shoulder_mount_offset`` lifts the first link above the mount's plane;
a wide shoulder housing (the PR2's hangs 0.49 m below its pan joint, 0.2 m across) can still reach
into the mount's body beside the plane: a wheel that rises above the mount. That is measured here
in the scene, where the mount's body is.
"""

from __future__ import annotations

import re

import numpy as np

from sct_drake.scene.arm_cut import JOINT_SAMPLES, joint_range
from sct_drake.scene.settings import PLANNER_CLEARANCE_M

#: Clearance kept above the deepest contact (the planner's own and as much again: a start the
#: planner's IK can keep clear of the mount), and the most the shoulder is raised.
MARGIN_M = 2 * PLANNER_CLEARANCE_M
MOST_M = 0.5


def _first_link_depth(model, mount_bodies: set, first_joint) -> float:
    """The deepest penetration of the first joint's link into the mount's bodies over the joint's
    range (:data:`JOINT_SAMPLES` positions, evenly)."""
    body_index, deepest = first_joint.child_body().index(), 0.0
    for value in np.linspace(*joint_range(first_joint), JOINT_SAMPLES):
        q = model.plant.GetPositions(model.plant_context).copy()
        q[first_joint.position_start()] = value
        model.set_positions(q)
        for contact in model.robot_contacts():
            pair = {contact.body_a, contact.body_b}
            if body_index in pair and pair & mount_bodies:
                deepest = max(deepest, contact.depth)
    return deepest


def shoulder_lift_clear_of_mount(scenario) -> float:
    """How far (m, along the mount frame's z) the scenario's arm must be raised for its first link
    to clear the body of ``robot.mount_frame`` over the first joint's whole range (0 when it does)."""
    import dataclasses

    from sct_drake.geometry.poses import Pose
    from sct_drake.planning.model import PlanningModel
    from sct_drake.scene.scenario import replace

    if "::" not in scenario.robot.mount_frame:
        return 0.0  # mounted on the world: nothing to clear
    mount_model = scenario.robot.mount_frame.partition("::")[0]
    raised = 0.0
    while True:
        pose = scenario.robot.mount_pose
        moved = Pose(xyz=[pose.xyz[0], pose.xyz[1], pose.xyz[2] + raised], rpy_deg=list(pose.rpy_deg))
        model = PlanningModel(replace(scenario, robot=dataclasses.replace(scenario.robot, mount_pose=moved, start_pose=None)))
        mount_bodies = set(model.plant.GetBodyIndices(model.plant.GetModelInstanceByName(mount_model)))
        depth = _first_link_depth(model, mount_bodies, model.handles.arm_joints[0])
        if depth == 0.0 or raised >= MOST_M:
            return raised
        raised = min(MOST_M, raised + depth + MARGIN_M)


#: ``setup --fit-reach``: the scene is moved toward the arm in steps of this (m), at most MOST_SHIFT_M.
SHIFT_STEP_M = 0.05
MOST_SHIFT_M = 0.5
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_XYZ = re.compile(rf"(xyz:\s*\[\s*)({_NUMBER})(\s*,\s*)({_NUMBER})")


def shifted_scene_text(scene_text: str, shift: np.ndarray) -> str:
    """``scene_text`` with every pose in its top-level ``objects:`` and ``obstacles:`` sections (an
    obstacle's waypoints too) moved by ``shift`` (m, world x and y); comments and the rest kept."""
    lines, section = scene_text.splitlines(), None
    for index, line in enumerate(lines):
        if line and not line.startswith((" ", "#", "-")):
            section = line.split(":", 1)[0]
        if section in ("objects", "obstacles"):
            lines[index] = _XYZ.sub(lambda m: f"{m.group(1)}{float(m.group(2)) + shift[0]:.4f}{m.group(3)}{float(m.group(4)) + shift[1]:.4f}", line)
    return "\n".join(lines) + ("\n" if scene_text.endswith("\n") else "")


def toward_arm(scenario, X_mount: np.ndarray) -> np.ndarray:
    """The unit horizontal direction from the scene's task object to the mount (the way to move the
    scene toward a shorter arm), or zero without a graspable or movable task object."""
    task_objects = [o for o in scenario.objects if not o.fixed] or list(scenario.objects)
    if not task_objects:
        return np.zeros(2)
    away = np.asarray(X_mount[:2]) - np.asarray(task_objects[0].pose.xyz[:2], dtype=float)
    norm = float(np.linalg.norm(away))
    return away / norm if norm > 1e-6 else np.zeros(2)
