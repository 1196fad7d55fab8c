"""Feasibility checking, steps A1 and A2 of the paper (sec. V-A).

Step A1 connects the activation pose (the current EE pose) to the closest entry pose of the TSR;
step A2 connects the via points of that sample (eq. 8) in order; the task is infeasible if either
fails. Near-obstacle segments are checked again on the controller's path, and a *marginal*
kinematic failure (:func:`marginal`) is confirmed on the controller's path before the task is
refused (``decided_by = "controller"``). Entry point: :func:`check_feasibility`.
The layered verdicts and the order of the clear refusals: docs/design-notes.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.planning.connect import MIN_MANIPULABILITY, VERIFY_NEAR_M, Connector, Reason
from sct_drake.planning.grasp import aperture_reason
from sct_drake.planning.rollout import Payload
from sct_drake.scene.tasks import Task

#: A kinematic failure within these margins is confirmed on the controller's path (module
#: docstring). Chosen by the threshold study (``sct_drake.experiments.table1.margins`` on the Drawer-V
#: sweeps of seeds 0 and 2, 800 trials; docs/results.md, Table I): precision rises with the
#: deviation margin up to 6 cm and not beyond (no controller verdict overturned a refusal more
#: than 5.2 cm off), and with the penetration margin up to 1 cm; at 2 cm the controller passed
#: a 1-2 cm collision that the simulated robot made. Seed 1 was held out.
CONFIRM_PENETRATION_M = 0.01
CONFIRM_DEVIATION_M = 0.06
CONFIRM_MANIPULABILITY_FRACTION = 0.5
#: How long the confirming rollout holds the desired pose at each via point (s; it ends earlier
#: once the arm is at rest): the Automaton pushes on until the EE is there. Measured on seed 2's
#: deviation refusals: 1.5 s left three rollouts short of a via point that 4 s and 10 s reached,
#: and 4 s and 10 s gave the same verdicts.
CONFIRM_SETTLE_S = 4.0
#: Whether a confirming rollout ends as soon as the desired pose has arrived and the EE is within
#: the transition tolerance (the SCT's own transition rule) instead of settling for up to
#: :data:`CONFIRM_SETTLE_S` and judging the EE where it settled. Not the same test: the settled EE
#: may have left the tolerance again (drifting in the null space, onto a joint stop) or hit
#: something while settling, and the next segment starts from an unsettled arm. Off: measured on
#: the Drawer-V sweep of seed 0 (400 predictions) it changed 11 verdicts (4 refusals became
#: feasible, 3 of them false refusals and 1 a true one; 7 refusals moved from A1 to A2), precision
#: 0.957 -> 0.975, recall 0.987 -> 0.981; on the bench 1 of 230 (A1 -> A2), with the confirmed
#: feasible starts 2-4x faster.
CONFIRM_UNTIL_AT_GOAL = False


@dataclass
class FeasibilityResult:
    """The outcome of A1-A2.

    ``failed_step`` is "A1" or "A2" (None if feasible), ``failed_via`` the name of the via point
    the failing connection was heading to, ``reason`` why, and ``joint_path`` the arm joint path
    found (up to the failure). ``b_entry`` are the TSR coordinates of the entry (step A1's
    target; where the check refused before seeking the entry, a start in collision, they are
    computed when first asked for); ``q_entry`` the arm configuration at the entry, the root of
    the B3 roadmap.
    """

    feasible: bool
    failed_step: str | None
    failed_via: str | None
    reason: Reason | None
    joint_path: list[np.ndarray]
    _b_entry: np.ndarray | Callable[[], np.ndarray]  # the coordinates, or how to compute them
    X_activation: RigidTransform
    q_entry: np.ndarray | None = None
    via_q: list[np.ndarray] = field(default_factory=list)
    time_s: float = 0.0
    #: Which layer decided: ``kinematic`` (the connect step) or ``controller`` (a marginal
    #: kinematic failure confirmed, or a near-obstacle segment refused, on the controller's path).
    decided_by: str = "kinematic"
    #: The kinematic layer's failure where the controller layer then decided (else None).
    kinematic_reason: Reason | None = None
    #: Where ``time_s`` went: seconds of IK, collision queries, rollouts, map queries and the rest
    #: (``sct_drake.planning.phases``).
    phases_s: dict = field(default_factory=dict)

    @property
    def b_entry(self) -> np.ndarray:
        if callable(self._b_entry):
            self._b_entry = self._b_entry()  # once, on first use
        return self._b_entry


def kinematic_verdict(result: FeasibilityResult) -> bool:
    """Whether the kinematic layer alone (the paper's A1-A2 on the kinematic path, without the
    controller-path layer) finds the task feasible, read from the layered ``result`` without a
    second check: a failure of the kinematic layer is kept in ``kinematic_reason`` where the
    controller layer then decided; a refusal by the controller layer of a chain that passed
    kinematically (a segment near an obstacle or riding a limit) is a pass for it."""
    if result.kinematic_reason is not None:
        return False
    if result.decided_by == "kinematic":
        return bool(result.feasible)
    return True


@dataclass(frozen=True)
class Margins:
    """How close to passing a kinematic failure must be to be confirmed on the controller's path
    (the layered verdicts of docs/design-notes.md): a penetration of at most ``penetration_m``, a
    joint at its limit or a tracking failure with the EE at most ``deviation_m`` off the path, a
    manipulability of at least ``manipulability_fraction`` of the floor. The defaults are the
    module's ``CONFIRM_*`` values (chosen by the margin study in docs/results.md, Table I)."""

    penetration_m: float = CONFIRM_PENETRATION_M
    deviation_m: float = CONFIRM_DEVIATION_M
    manipulability_fraction: float = CONFIRM_MANIPULABILITY_FRACTION

    @classmethod
    def every_measured(cls) -> "Margins":
        """Confirm every failure that has a measure (the threshold study's setting)."""
        return cls(np.inf, np.inf, 0.0)

    @classmethod
    def kinematic_only(cls) -> "Margins":
        """Confirm nothing: the kinematic layer alone decides refusals."""
        return cls(-1.0, -1.0, np.inf)


def marginal(reason: Reason | None, margins: Margins | None = None) -> bool:
    """Whether a kinematic failure is close enough to passing to be confirmed on the controller's
    path (``margins``, default :class:`Margins`); a failure without a measure is clear."""
    margins = margins or Margins()
    if reason is None or reason.measure is None:
        return False
    if reason.kind == "collision":
        return reason.measure <= margins.penetration_m
    if reason.kind in ("joint_limit", "unreachable"):
        return reason.measure <= margins.deviation_m
    if reason.kind == "singularity":
        return reason.measure >= margins.manipulability_fraction * MIN_MANIPULABILITY
    return False


def held_payload(
    connector: Connector, task: Task, poses: list[RigidTransform], via_index: int, X_held: RigidTransform | None = None
) -> Payload | None:
    """The object the arm carries on its path to via point ``via_index``: in a task that lifts its
    object, on the paths after the hand closed (``TaskTemplate.carried``), the object's weight at
    its centre of mass as the hand holds it, the hand at the grasp via point of ``poses`` (or at
    ``X_held``, where it holds the object now), lifted off its support above the height it has
    with the hand at that grasp via point. None on other paths."""
    carried = task.template.carried()
    if carried is None or via_index not in carried[1]:
        return None
    X_grasp = poses[carried[0]]
    return connector.held_payload(task.object_id, X_grasp if X_held is None else X_held, X_grasp)


def confirm_on_controller_path(connector: Connector, task: Task, segments: list[tuple], q_start: np.ndarray):
    """Rolls ``segments`` ([(X_start, X_goal, allowed, via index, payload)]) out on the
    controller's path, each from where the previous ended, the payload (:func:`held_payload`, or
    None) in the hand. Returns ``(reason or None, via index it failed at or None, the rollout's
    configuration at the end of each segment)``."""
    q = np.asarray(q_start, dtype=float)
    ends = []
    for X_start, X_goal, allowed, via_index, payload in segments:
        reason, q = connector.verify_on_controller_path(
            X_start,
            X_goal,
            q,
            allowed=allowed,
            settle_s=CONFIRM_SETTLE_S,
            tolerances=task.tolerances,
            until_at_goal=CONFIRM_UNTIL_AT_GOAL,
            payload=payload,
        )
        if reason is not None:
            return reason, via_index, ends
        ends.append(q)
    return None, None, ends


@dataclass
class Segment:
    """One connection of the chain: EE poses, the arm configuration it starts from, the contacts
    it allows, its kinematic joint path, and the index of the via point it heads to."""

    X_start: RigidTransform
    X_goal: RigidTransform
    q_start: np.ndarray
    allowed: frozenset
    q_path: list[np.ndarray]
    via_index: int


def allowed_contacts(connector: Connector, task: Task, via_index: int):
    """Expected contacts on the path that ends at via point ``via_index`` (the grasp and after;
    computed once per object and frame, the plant's bodies being fixed)."""
    if task.template.via_points[via_index].expected_contact:
        key = (task.object_id, task.template.object_frame)
        if key not in connector.expected_contacts:
            connector.expected_contacts[key] = connector.model.handles.expected_contacts(*key)
        return connector.expected_contacts[key]
    return frozenset()


def connect_chain(
    connector: Connector, task: Task, b: np.ndarray, q_first: np.ndarray, *, segments: list | None = None, poses: list | None = None
) -> tuple[bool, list[np.ndarray], Reason | None, int | None, list[np.ndarray]]:
    """Connects e^1 ... e^n of sample ``b`` (eq. 8) from arm configuration ``q_first`` at e^1.

    Returns (success, joint path, reason, index of the via point it failed heading to, the arm
    configuration at each via point reached). ``segments``: a list that receives a
    :class:`Segment` per connection made; ``poses``: ``task.tsr.poses(b)`` if the caller has them.
    """
    poses = task.tsr.poses(b) if poses is None else poses
    q = q_first
    path: list[np.ndarray] = []
    via_q = [q_first]
    for index in range(1, len(poses)):
        allowed = allowed_contacts(connector, task, index)
        result = connector.connect(poses[index - 1], poses[index], q, allowed=allowed, tolerances=task.tolerances)
        if segments is not None:
            segments.append(Segment(poses[index - 1], poses[index], q, allowed, result.q_path, index))
        path.extend(result.q_path)
        if not result.success:
            return False, path, result.reason, index, via_q
        q = result.q_end
        via_q.append(q)
    return True, path, None, None, via_q


def check_feasibility(connector: Connector, task: Task, q_full: np.ndarray, *, margins: Margins | None = None) -> FeasibilityResult:
    """Steps A1-A2 from configuration ``q_full`` (the whole plant: arm, hand, objects).

    The configuration is copied into the planning context; the simulation is never touched.
    ``margins``: which kinematic failures the controller layer confirms (default :class:`Margins`).
    """
    start = time.perf_counter()
    phases_before = connector.times.snapshot()
    connector.set_configuration(q_full)
    q_arm = connector.arm()
    # The controller's null space holds the activation posture; the IK's secondary task does too.
    connector.set_posture(q_arm)
    X_activation = connector.end_effector_pose()
    names = [via.name for via in task.template.via_points]
    b_entry = lambda: task.tsr.closest(X_activation)  # noqa: E731 (sought only once the start is known valid)

    def result(feasible, step, via, reason, path, q_entry=None, via_q=(), decided_by="kinematic", kinematic_reason=None):
        elapsed = time.perf_counter() - start
        return FeasibilityResult(
            feasible,
            step,
            via,
            reason,
            path,
            b_entry,
            X_activation,
            q_entry,
            list(via_q),
            elapsed,
            decided_by,
            kinematic_reason,
            connector.times.since(phases_before, elapsed),
        )

    def confirm(first_via: int, q_from, kinematic_path, via_q_before, kinematic_reason):
        """The controller layer from segment ``first_via`` (0: A1) to the last via point."""
        starts = [X_activation] + poses[:-1]
        chain = [
            (starts[k], poses[k], allowed_contacts(connector, task, k), k, held_payload(connector, task, poses, k))
            for k in range(first_via, len(poses))
        ]
        reason, failed, ends = confirm_on_controller_path(connector, task, chain, q_from)
        if reason is not None:
            return result(
                False,
                "A1" if failed == 0 else "A2",
                names[failed],
                reason,
                kinematic_path,
                decided_by="controller",
                kinematic_reason=kinematic_reason,
            )
        via_q = list(via_q_before) + ends
        q_entry = ends[0] if first_via == 0 else via_q_before[0]
        return result(True, None, None, None, kinematic_path + ends, q_entry, via_q, decided_by="controller", kinematic_reason=kinematic_reason)

    # A task that closes the hand needs a hand (a robot with no hand joints cannot grasp).
    if not connector.model.handles.hand_joints and any(state.until == "hand_closed" for state in task.template.states):
        return result(False, "A1", names[0], Reason("no_hand", f"the {task.template.name} task grasps, and the robot has no hand joints"), [])
    # A 6-D pose needs six arm joints: with fewer the connect step's IK (which tracks every axis
    # of the pose) is singular everywhere; serving such an arm within a region's free axes is not built.
    joints = len(connector.model.handles.arm_joints)
    if joints < 6:
        detail = f"the arm has {joints} joints and the {task.template.name} task's poses need 6 (tasks within a region's free axes are not built)"
        return result(False, "A1", names[0], Reason("too_few_joints", detail), [])
    # The start itself must be valid (a start in collision is infeasible at A1, whatever the entry:
    # it is refused before the entry is sought, and the result computes b_entry when asked).
    reason = connector.check_configuration(q_arm)
    if reason is not None:
        return result(False, "A1", names[0], reason, [])
    b_entry = task.tsr.closest(X_activation)  # the entry of step A1
    poses = task.tsr.poses(b_entry)  # e^1_entry ... e^n_entry (eq. 8)
    entry = poses[0]
    # An object wider than the open hand cannot be grasped by any path (``planning.grasp``).
    reason = aperture_reason(connector.model, task, poses)
    if reason is not None:
        return result(False, "A1", names[0], reason, [])
    # A via point that no posture of the arm reaches fails at once (no path is built toward it).
    for index, pose in enumerate(poses):
        reason = connector.out_of_reach(pose.translation())
        if reason is not None:
            return result(False, "A1" if index == 0 else "A2", names[index], reason, [])
    # The reachability map's shell (``planning.reachability``) proves some via points out of reach
    # for every configuration: every path to them fails, kinematically and on the controller's path.
    # The entry's is refused at A1 at once; a later one at A2 once A1 has passed kinematically (a
    # failing A1 is handled as ever, since its confirmation decides between A1 and A2).
    beyond = next(
        (
            (index, reason)
            for index, pose in enumerate(poses)
            if (reason := connector.beyond_map(pose.translation(), task.tolerances, what=f"the {names[index]} via point"))
        ),
        None,
    )
    if beyond is not None and beyond[0] == 0:
        return result(False, "A1", names[0], beyond[1], [])
    # Step A1: activation pose -> closest entry pose.
    allowed = allowed_contacts(connector, task, 0)
    a1 = connector.connect(X_activation, entry, q_arm, allowed=allowed, tolerances=task.tolerances)
    if not a1.success:
        if marginal(a1.reason, margins):  # the layered verdict: ask the controller before refusing
            return confirm(0, q_arm, a1.q_path, [], a1.reason)
        return result(False, "A1", names[0], a1.reason, a1.q_path)
    q_entry = a1.q_end
    if beyond is not None:
        return result(False, "A2", names[beyond[0]], beyond[1], a1.q_path, q_entry, [q_entry])
    # Step A2: through the chain of offsets of b_entry.
    segments = [Segment(X_activation, entry, q_arm, allowed, a1.q_path, 0)]
    ok, path, reason, failed_index, via_q = connect_chain(connector, task, b_entry, q_entry, segments=segments)
    joint_path = a1.q_path + path
    kinematic_reason = None if ok else reason
    if not ok:
        if marginal(reason, margins):
            confirmed = confirm(failed_index, via_q[-1], joint_path, via_q, reason)
            if not confirmed.feasible:
                return confirmed
            # The controller passed the rest; the kinematic segments before it are verified below.
            via_q, joint_path = confirmed.via_q, confirmed.joint_path
            segments = segments[:failed_index]
        else:
            return result(False, "A2", names[failed_index], reason, joint_path, q_entry, via_q)
    decided_by = "kinematic" if ok else "controller"
    # The kinematic chain passed: segments that bring the arm near an obstacle are checked again
    # on the impedance controller's own path (sec. VI-D; connect.VERIFY_NEAR_M).
    # A segment whose kinematic path rides a joint limit is marginal too: the controller's arm
    # stops at the limit where the IK slid along it, so its rollout must also reach the via point.
    for segment in segments:
        reason = None
        if connector.rides_limit(segment.q_path):
            reason, _ = connector.verify_on_controller_path(
                segment.X_start,
                segment.X_goal,
                segment.q_start,
                allowed=segment.allowed,
                settle_s=CONFIRM_SETTLE_S,
                tolerances=task.tolerances,
                until_at_goal=CONFIRM_UNTIL_AT_GOAL,
                payload=held_payload(connector, task, poses, segment.via_index),
            )
        elif connector.passes_near(segment.q_path, VERIFY_NEAR_M, allowed=segment.allowed):
            reason = connector.verify_on_controller_path(
                segment.X_start,
                segment.X_goal,
                segment.q_start,
                allowed=segment.allowed,
                payload=held_payload(connector, task, poses, segment.via_index),
            )
        if reason is not None:
            step = "A1" if segment.via_index == 0 else "A2"
            return result(
                False, step, names[segment.via_index], reason, joint_path, q_entry, via_q, decided_by="controller", kinematic_reason=kinematic_reason
            )
    return result(True, None, None, None, joint_path, q_entry, via_q, decided_by=decided_by, kinematic_reason=kinematic_reason)
