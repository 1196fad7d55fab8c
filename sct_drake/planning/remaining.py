"""Re-checking an active task (steps A1-A2 again while the scene changes).

:func:`recheck_remaining` asks whether the rest of an active task can still be done from the
measured configuration with objects and obstacles where they are now: A1-A2 on the states still
to come, with the grasped object's contacts expected after the grasp, moving obstacles checked
where they will be within ``horizon_s`` with a clearance ``margin_m``, and the task re-anchored
where its object is now (:func:`reanchored`). The differences from A1-A2: docs/design-notes.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.planning.connect import Connector, Reason
from sct_drake.planning.feasibility import allowed_contacts, confirm_on_controller_path, held_payload, marginal
from sct_drake.planning.instantiation import SharedControlTemplate, instantiate
from sct_drake.scene.tasks import Task

#: Samples of the obstacles' extrapolation (s).
HORIZON_STEP_S = 0.25


@dataclass(frozen=True)
class RecheckResult:
    """One re-check: ``feasible``; if not, ``failed_via`` (the via point the failing connection
    headed to; ``current`` for the configuration now) and ``reason``; ``moved_m`` how far the
    task's frame moved from the SCT's; ``sct`` the SCT re-anchored at the object's new place
    (None unless it moved beyond the transition tolerance and the check passed)."""

    task_id: str
    feasible: bool
    failed_via: str | None
    reason: Reason | None
    time_s: float
    moved_m: float = 0.0
    sct: SharedControlTemplate | None = None

    def to_json(self) -> dict:
        return {
            "task": self.task_id,
            "feasible": self.feasible,
            "failed_step": None if self.feasible else "recheck",
            "failed_via": self.failed_via,
            "reason": self.reason.to_dict() if self.reason else None,
            "moved_m": self.moved_m,
            "time_s": self.time_s,
        }


def reanchored(sct: SharedControlTemplate, task: Task) -> SharedControlTemplate:
    """``sct`` moved with its object: the same bounds and sample in the frame of ``task`` (the
    task placed at the object's new pose), the approach from the same activation pose."""
    from sct_drake.planning.feasibility import FeasibilityResult

    tsr = task.tsr.refined(sct.tsr.bounds)
    feasibility = FeasibilityResult(True, None, None, None, [], np.array(sct.b_entry), sct.X_activation)
    return instantiate(task, tsr, feasibility)


def _obstacle_placements(model, v_full: np.ndarray | None, horizon_s: float) -> list[tuple[float, list[tuple]]]:
    """``[(dt, [(body, X_WB at dt), ...]), ...]`` for dt = 0, HORIZON_STEP_S, ... <= horizon_s."""
    handles, plant, context = model.handles, model.plant, model.plant_context
    bodies = [plant.get_body(b) for b in sorted(handles.obstacle_bodies)]
    now = [(body, plant.GetFreeBodyPose(context, body)) for body in bodies]
    velocities = {}
    if v_full is not None and horizon_s > 0:
        for body in bodies:
            start = body.floating_velocities_start_in_v()
            velocities[body.index()] = np.asarray(v_full)[start + 3 : start + 6]  # [w, v] of a quaternion floating joint
    placements = [(0.0, now)]
    for dt in np.arange(HORIZON_STEP_S, horizon_s + 1e-9, HORIZON_STEP_S) if velocities else ():
        placements.append((float(dt), [(body, RigidTransform(X.rotation(), X.translation() + velocities[body.index()] * dt)) for body, X in now]))
    return placements


def obstacle_clearance_reason(connector: Connector, q_path: list[np.ndarray], v_full, *, margin_m: float, horizon_s: float) -> Reason | None:
    """The first configuration of ``q_path`` within ``margin_m`` of an obstacle placed where it is or
    will be within ``horizon_s`` (docs/design-notes.md), as a collision reason; None if clear."""
    model = connector.model
    obstacles = model.handles.obstacle_bodies
    if not obstacles or not q_path:
        return None
    plant, context = model.plant, model.plant_context
    q_base = plant.GetPositions(context).copy()
    placements = _obstacle_placements(model, v_full, horizon_s)
    label = model.handles.body_label
    reason = None
    for dt, placement in placements:
        for body, X in placement:
            plant.SetFreeBodyPose(context, body, X)
        connector.set_configuration(plant.GetPositions(context))  # the connector keeps the full configuration
        for q in q_path:
            connector.set_arm(q)
            near = [c for c in model.robot_near_misses(max(margin_m, 1e-6)) if (c.body_a in obstacles) != (c.body_b in obstacles)]
            if near:
                closest = max(near, key=lambda c: c.depth)
                distance = margin_m - closest.depth
                robot, obstacle = (closest.body_a, closest.body_b) if closest.body_b in obstacles else (closest.body_b, closest.body_a)
                when = "" if dt == 0.0 else f" where it will be in {dt:.2g} s"
                what = (
                    f"penetrates {label(obstacle)} by {-distance * 1000:.0f} mm"
                    if distance < 0
                    else f"comes within {distance * 1000:.0f} mm of {label(obstacle)}"
                )
                reason = Reason(
                    "collision",
                    f"{label(robot)} {what}{when} (clearance {margin_m * 1000:.0f} mm)",
                    sorted({label(robot), label(obstacle)}),
                    max(-distance, 0.0),
                )
                break
        if reason is not None:
            break
    connector.set_configuration(q_base)  # the obstacles back where they are
    return reason


def recheck_remaining(
    connector: Connector,
    task: Task,
    b: np.ndarray,
    first_via: int,
    q_full: np.ndarray,
    *,
    grasped: bool,
    v_full: np.ndarray | None = None,
    margin_m: float = 0.0,
    horizon_s: float = 0.0,
) -> tuple[bool, str | None, Reason | None]:
    """A1-A2 for the via points ``first_via`` ... of sample ``b`` from configuration ``q_full``
    (docs/design-notes.md): ``(feasible, failed via point name, reason)``."""
    handles = connector.model.handles
    connector.set_configuration(q_full)
    # A measured joint a hair past its limit (the plant's limits are stiff springs, a push
    # reaches them) is at its limit: the configuration to plan from.
    lower, upper = handles.arm_position_limits()
    q_arm = np.clip(connector.arm(), lower, upper)
    connector.set_arm(q_arm)
    connector.set_posture(q_arm)
    held = handles.expected_contacts(task.object_id, task.template.object_frame) if grasped else frozenset()
    names = [via.name for via in task.template.via_points]
    obstacle_labels = {handles.body_label(body) for body in handles.obstacle_bodies}
    poses = task.tsr.poses(np.asarray(b, dtype=float))
    reason = connector.check_configuration(q_arm, allowed=held | allowed_contacts(connector, task, first_via))
    if reason is not None:
        return False, "current", reason
    X = connector.end_effector_pose()
    starts = [X] + poses[first_via:-1]
    q, path = q_arm, [q_arm]
    for k, X_start in zip(range(first_via, len(poses)), starts):
        allowed = held | allowed_contacts(connector, task, k)
        result = connector.connect(X_start, poses[k], q, allowed=allowed, tolerances=task.tolerances)
        path.extend(result.q_path)
        if not result.success:
            obstacle = bool(set(result.reason.bodies) & obstacle_labels)
            if obstacle or not marginal(result.reason):  # an obstacle in the way is no marginal verdict
                return False, names[k], result.reason
            X_held = X if grasped else None  # the object in the hand now, where it holds it
            chain = [
                (starts[j - first_via], poses[j], held | allowed_contacts(connector, task, j), j, held_payload(connector, task, poses, j, X_held))
                for j in range(k, len(poses))
            ]
            confirmed, failed, ends = confirm_on_controller_path(connector, task, chain, q)
            if confirmed is not None:
                return False, names[failed], confirmed
            path.extend(ends)
            break
        q = result.q_end
    reason = obstacle_clearance_reason(connector, path, v_full, margin_m=margin_m, horizon_s=horizon_s)
    if reason is not None:
        return False, names[first_via], reason
    return True, None, None


def handled(sct: SharedControlTemplate, state_index: int) -> bool:
    """Whether the task has grasped its object by state ``state_index`` (the hand closed in it or
    before it): from then on the object moves because the task moves it (a drawer pulled open, a
    mug lifted, then released), so it is neither watched for moves nor the place of the rest."""
    return any(state.template.hand == "closed" for state in sct.states[: state_index + 1])


def recheck(
    connector: Connector,
    task: Task,
    sct: SharedControlTemplate,
    state_index: int,
    b,
    q_full: np.ndarray,
    *,
    v_full=None,
    margin_m: float = 0.0,
    horizon_s: float = 0.0,
) -> RecheckResult:
    """The re-check of the active ``sct`` in state ``state_index`` at sample ``b``, with ``task``
    placed where its object is in ``q_full`` (docs/design-notes.md)."""
    start = time.perf_counter()
    state = sct.states[state_index].template
    first_via = state.to_via
    grasped = state.hand == "closed"
    if handled(sct, state_index):  # the task moves its object on purpose: the rest stays where the SCT was placed
        task = sct.task
    moved = float(np.linalg.norm(task.tsr.X_0w.translation() - sct.tsr.X_0w.translation()))
    ok, failed_via, reason = recheck_remaining(
        connector, task, b, first_via, q_full, grasped=grasped, v_full=v_full, margin_m=margin_m, horizon_s=horizon_s
    )
    anchored = reanchored(sct, task) if ok and not handled(sct, state_index) and moved > task.tolerances.transition_position_m else None
    return RecheckResult(task.object_id, ok, failed_via, reason, time.perf_counter() - start, moved, anchored)
