"""Fallback on refusal: where near the hand the task *would* be feasible (paper sec. VI-D, VII).

:func:`suggest_activation_pose` looks, after a refusal, for an activation pose near the user's
current EE pose ``X_cur`` (within ``radius_m`` under :func:`sct_drake.geometry.tsr.pose_distance`)
that the arm reaches from its current configuration in default mode and from which the task
passes A1-A2, so a returned suggestion is feasible by construction. Candidates come from the task
side (:func:`task_side_candidates`) and the user side (:func:`user_side_candidates`), tried nearest
first through a cheap kinematic screen, then the full check, within ``budget_s``.
The search in detail: docs/design-notes.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.geometry.so3 import rotation_angle
from sct_drake.geometry.tsr import ROTATION_WEIGHT_M_PER_RAD, pose_distance
from sct_drake.planning.connect import Connector
from sct_drake.planning.fallback_candidates import stratified_samples, task_side_candidates, user_side_candidates, user_side_rotations
from sct_drake.planning.feasibility import allowed_contacts, check_feasibility, connect_chain, marginal
from sct_drake.scene.tasks import Task

#: Default search radius (m, under the pose metric of docs/design-notes.md).
DEFAULT_RADIUS_M = 0.3
#: Wall-clock cap of one search (s); the target is 1 s median, 3 s at most.
DEFAULT_BUDGET_S = 3.0
#: TSR samples of the task side (besides the refused entry sample): stratified, 15° apart over a
#: turn of a free yaw, so that a window of feasible entries 30° wide always holds one.
TASK_SAMPLES = 24
#: Marginal screens (see docs/design-notes.md) fully checked in the first pass at most: the
#: controller layer passes them for some tasks (Container) and hardly ever for others (Drawer-H).
MARGINAL_FIRST_PASS = 1
#: Full A1-A2 checks at most per search (the deterministic budget).
MAX_FULL_CHECKS = 10
#: What a full check is taken to cost before one has been timed (s): no full check starts unless
#: the longest one so far would end before the wall-clock cap.
FULL_CHECK_ESTIMATE_S = 0.25
#: A reach from a start in contact may not push a contact present at the start deeper than this (m).
START_CONTACT_SLACK_M = 0.001
#: Candidates (reached poses) this close (pose metric, m) to one already fully checked are skipped:
#: a failed full check rules out its neighbourhood, so the checks spread over the region.
NEIGHBOURHOOD_M = 0.03


@dataclass(frozen=True)
class Suggestion:
    """An activation pose from which the task is feasible: the EE pose ``xyz`` (m, world =
    wheelchair frame) and ``rpy`` (rad, Drake's RollPitchYaw) reached at arm configuration ``q``;
    ``displacement_m`` and ``rotation_rad`` from the current EE pose, ``offset_xyz`` the
    displacement vector (world frame); ``distance_m`` the pose metric; ``time_s`` the search's
    wall time; ``source``: ``task`` (on a backward path) or ``user`` (around the hand)."""

    xyz: tuple
    rpy: tuple
    q: tuple
    displacement_m: float
    rotation_rad: float
    time_s: float
    offset_xyz: tuple = (0.0, 0.0, 0.0)
    distance_m: float = 0.0
    source: str = "user"

    @property
    def pose(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(np.array(self.rpy)), np.array(self.xyz))

    def to_json(self) -> dict:
        return {
            "xyz": list(self.xyz),
            "rpy": list(self.rpy),
            "q": list(self.q),
            "displacement_m": self.displacement_m,
            "rotation_rad": self.rotation_rad,
            "time_s": self.time_s,
            "offset_xyz": list(self.offset_xyz),
            "distance_m": self.distance_m,
            "source": self.source,
        }


@dataclass(frozen=True)
class FallbackResult:
    """:func:`suggest_activation_pose`'s answer: a :class:`Suggestion`, or None and ``reason``."""

    suggestion: Suggestion | None
    reason: str | None
    time_s: float
    candidates: int = 0
    screened: int = 0
    full_checks: int = 0
    budget_hit: bool = False


@dataclass(frozen=True)
class Candidate:
    X: RigidTransform
    distance: float
    source: str
    order: int


class _StartContacts:
    """Pairs in contact at the current configuration, and how deep: a reach may leave them."""

    def __init__(self, connector: Connector):
        self.connector = connector
        contacts = connector.model.robot_contacts()
        self.depth = {}
        for c in contacts:
            key = frozenset((c.body_a, c.body_b))
            self.depth[key] = max(self.depth.get(key, 0.0), c.depth)
        self.allowed = frozenset(self.depth)

    def deeper(self, q_path) -> bool:
        """Whether a pair in contact at the start gets deeper than it was on ``q_path``."""
        if not self.depth:
            return False
        for q in q_path:
            self.connector.set_arm(q)
            for c in self.connector.model.robot_contacts():
                key = frozenset((c.body_a, c.body_b))
                if key in self.depth and c.depth > self.depth[key] + START_CONTACT_SLACK_M:
                    return True
        return False


def _kinematic_screen(connector: Connector, task: Task, q_arm: np.ndarray, X: RigidTransform, b: np.ndarray) -> str:
    """A1 and A2's kinematic connects from ``q_arm`` (EE at ``X``, its closest entry sample
    ``b``): ``clean`` (they pass), ``marginal`` (they fail within the margins of the layered
    verdict, which the controller layer may overturn) or ``fail``."""
    connector.set_posture(q_arm)
    poses = task.tsr.poses(b)
    if connector.check_configuration(q_arm) is not None:
        return "fail"
    a1 = connector.connect(X, poses[0], q_arm, allowed=allowed_contacts(connector, task, 0), tolerances=task.tolerances)
    if not a1.success:
        return "marginal" if marginal(a1.reason) else "fail"
    ok, _, reason, _, _ = connect_chain(connector, task, b, a1.q_end)
    return "clean" if ok else "marginal" if marginal(reason) else "fail"


def suggest_activation_pose(
    connector: Connector,
    task: Task,
    q_full: np.ndarray,
    *,
    radius_m: float = DEFAULT_RADIUS_M,
    budget_s: float = DEFAULT_BUDGET_S,
    seed: int = 0,
    max_full_checks: int = MAX_FULL_CHECKS,
    rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD,
) -> FallbackResult:
    """The nearest activation pose within ``radius_m`` of the EE at ``q_full`` from which ``task``
    passes A1-A2 and which the arm reaches from ``q_full`` in default mode (docs/design-notes.md).

    ``connector``: the planner's (its planning context is overwritten; the simulation's never
    touched); ``task``: placed where the objects are in ``q_full``."""
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ValueError(f"radius_m must be a finite number > 0, got {radius_m}")
    if not (np.isfinite(budget_s) and budget_s > 0):
        raise ValueError(f"budget_s must be a finite number of seconds > 0, got {budget_s}")
    start = time.perf_counter()
    deadline = start + budget_s
    q_full = np.array(q_full, dtype=float)
    connector.set_configuration(q_full)
    q_cur = connector.arm()
    X_cur = connector.end_effector_pose()
    contacts = _StartContacts(connector)
    b_refused = task.tsr.closest(X_cur, rotation_weight=rotation_weight)
    R_entry = task.tsr.poses(b_refused)[0].rotation()
    b_list = [b_refused] + stratified_samples(task.tsr, TASK_SAMPLES, np.random.default_rng(seed))
    connector.set_posture(q_cur)
    raw, feasible_entries = task_side_candidates(connector, task, X_cur, q_cur, b_list, radius_m, rotation_weight, deadline)
    rotations = user_side_rotations(X_cur, R_entry, feasible_entries, rotation_weight)
    raw += user_side_candidates(X_cur, rotations, radius_m)
    candidates = []
    for order, (X, source) in enumerate(raw):
        distance = pose_distance(X_cur, X, rotation_weight=rotation_weight)
        if distance <= radius_m:
            candidates.append(Candidate(X, distance, source, order))
    candidates.sort(key=lambda c: (round(c.distance, 6), c.order))
    screened = full = 0
    budget_hit = False
    checked: list[RigidTransform] = []  # poses of the full checks made

    def near_checked(X) -> bool:
        return any(pose_distance(X, Y, rotation_weight=rotation_weight) < NEIGHBOURHOOD_M for Y in checked)

    def result(suggestion, reason):
        return FallbackResult(suggestion, reason, time.perf_counter() - start, len(candidates), screened, full, budget_hit)

    deferred: list[tuple[Candidate, np.ndarray, RigidTransform, float]] = []  # marginal screens, for the second pass

    full_check_s = [FULL_CHECK_ESTIMATE_S]  # the longest full check so far: none starts that would end past the cap

    def out_of_time() -> bool:
        return time.perf_counter() + full_check_s[0] > deadline

    def full_check(candidate: Candidate, q_arm: np.ndarray, X_there: RigidTransform, distance: float) -> Suggestion | None:
        """The suggestion's own A1-A2 check, from its configuration: the one returned."""
        nonlocal full
        full += 1
        checked.append(X_there)
        q_there = q_full.copy()
        q_there[connector.model.handles.arm_position_indices] = q_arm
        started = time.perf_counter()
        feasible = check_feasibility(connector, task, q_there).feasible
        full_check_s[0] = max(full_check_s[0], time.perf_counter() - started)
        if not feasible:
            return None
        offset = X_there.translation() - X_cur.translation()
        return Suggestion(
            xyz=tuple(float(v) for v in X_there.translation()),
            rpy=tuple(float(v) for v in RollPitchYaw(X_there.rotation()).vector()),
            q=tuple(float(v) for v in q_arm),
            displacement_m=float(np.linalg.norm(offset)),
            rotation_rad=float(rotation_angle(X_cur.rotation(), X_there.rotation())),
            time_s=time.perf_counter() - start,
            offset_xyz=tuple(float(v) for v in offset),
            distance_m=float(distance),
            source=candidate.source,
        )

    # First pass: in order of distance, a full check for each candidate whose kinematic screen is
    # clean (and for the first MARGINAL_FIRST_PASS marginal ones).
    marginal_tries = 0
    for candidate in candidates:
        if time.perf_counter() > deadline:
            budget_hit = True
            break
        if full >= max_full_checks:
            break
        if near_checked(candidate.X):
            continue
        screened += 1
        # Reach it from where the arm is, in default mode (the null space holds the current posture).
        connector.set_configuration(q_full)
        connector.set_posture(q_cur)
        reach = connector.connect(X_cur, candidate.X, q_cur, allowed=contacts.allowed)
        if not reach.success or contacts.deeper(reach.q_path):
            continue
        q_arm = reach.q_end if reach.q_path else q_cur
        X_there = connector.end_effector_pose(q_arm)
        distance = pose_distance(X_cur, X_there, rotation_weight=rotation_weight)
        if distance > radius_m or near_checked(X_there):
            continue
        b = task.tsr.closest(X_there)  # A1's entry from there
        if pose_distance(X_there, task.tsr.poses(b)[0]) > task.template.activation_distance:
            continue  # arriving there would not make the state machine check the task again
        verdict = _kinematic_screen(connector, task, q_arm, X_there, b)
        if verdict == "marginal" and marginal_tries < MARGINAL_FIRST_PASS:
            marginal_tries += 1
        elif verdict == "marginal":
            deferred.append((candidate, q_arm, X_there, distance))
            continue
        elif verdict != "clean":
            continue
        if out_of_time():
            budget_hit = True
            break
        suggestion = full_check(candidate, q_arm, X_there, distance)
        if suggestion is not None:
            return result(suggestion, None)
    # Second pass: the marginal ones (the controller layer may pass them), in order of distance.
    for candidate, q_arm, X_there, distance in deferred:
        if out_of_time():
            budget_hit = True
            break
        if full >= max_full_checks:
            break
        if near_checked(X_there):
            continue
        suggestion = full_check(candidate, q_arm, X_there, distance)
        if suggestion is not None:
            return result(suggestion, None)
    tried = f"{screened} of {len(candidates)} candidates tried, {full} fully checked"
    if not feasible_entries:
        tried += f"; no entry of the {len(b_list)} sampled from the task's region passed A2 from an arm configuration there"
    if budget_hit:
        return result(None, f"no feasible activation pose found within {radius_m:g} m before the time budget of {budget_s:.1f} s ({tried})")
    return result(None, f"no activation pose within {radius_m:g} m of the hand is both reachable from here and feasible ({tried})")


def suggestion_in_words(suggestion: Suggestion, *, threshold_m: float = 0.01) -> str:
    """The suggestion as a phrase in the wheelchair's frame (= the world frame, in which the
    wheelchair stands at the origin facing +x: +x forward, +y left, +z up), e.g. "12 cm to the
    left and 5 cm lower, the hand turned 20°"; components under ``threshold_m`` are left out."""
    dx, dy, dz = suggestion.offset_xyz
    parts = []
    for value, positive, negative in ((dy, "to the left", "to the right"), (dx, "further forward", "further back"), (dz, "higher", "lower")):
        if abs(value) >= threshold_m:
            parts.append(f"{abs(value) * 100:.0f} cm {positive if value > 0 else negative}")
    turned = np.degrees(suggestion.rotation_rad)
    if turned >= 5.0:
        parts.append(f"the hand turned {turned:.0f}°")
    if not parts:
        return "where the hand is now (within 1 cm)"
    return ", ".join(parts[:-1]) + (" and " if len(parts) > 1 else "") + parts[-1]


def describe_result(result: FallbackResult) -> list[str]:
    """The lines ``sct-drake check --suggest`` prints for a search's result."""
    s = result.suggestion
    if s is None:
        return [f"no suggestion: {result.reason} (searched {result.time_s:.2f} s)"]
    return [
        f"suggestion: feasible from {suggestion_in_words(s)} (directions as seen from the wheelchair: forward +x, left +y, "
        f"up +z of the world frame, where the wheelchair stands)",
        f"  move the hand {s.displacement_m * 100:.1f} cm and turn it {np.degrees(s.rotation_rad):.0f} deg, to xyz "
        f"[{', '.join(f'{v:.3f}' for v in s.xyz)}] m, rpy [{', '.join(f'{v:.3f}' for v in s.rpy)}] rad; reachable from here "
        f"in default mode, A1-A2 re-checked from there; found in {s.time_s:.2f} s",
    ]
