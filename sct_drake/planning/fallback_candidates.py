"""The candidate activation poses of the fallback search (:mod:`sct_drake.planning.fallback`,
paper sec. VI-D: "bidirectionally between the goal and the start"): the task side's backward
connects from entry poses whose chain passes, and the user side's poses around the hand.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.geometry.interpolation import slerp_pose
from sct_drake.geometry.so3 import rotation_angle
from sct_drake.geometry.tsr import ROTATION_WEIGHT_M_PER_RAD, pose_distance
from sct_drake.planning.connect import Connector
from sct_drake.planning.feasibility import allowed_contacts, connect_chain
from sct_drake.scene.tasks import Task

#: Two orientations of the user side closer than this (rad) are one.
DISTINCT_ROTATION_RAD = 0.05
#: Waypoints of a backward connect kept clear of where it failed.
BACKWARD_BACKOFF = 2
#: Every how many waypoints of a backward path a candidate is taken (the last clear one always).
BACKWARD_STRIDE = 3
#: User-side shells (m) and directions: the 6 faces and 8 corners of a cube, normalised.
USER_SHELLS_M = (0.03, 0.06, 0.1, 0.15, 0.2, 0.25, 0.3)
USER_DIRECTIONS = tuple(np.array(d) / np.linalg.norm(d) for d in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, d)) in (1, 3))
#: Local IK calls (each up to the connector's iterations) to put the arm at a task-side entry pose.
ENTRY_IK_CALLS = 6


def _rotation_toward(R_from: RotationMatrix, R_to: RotationMatrix, fraction: float) -> RotationMatrix:
    return slerp_pose(RigidTransform(R_from), RigidTransform(R_to), fraction).rotation()


def user_side_rotations(
    X_cur: RigidTransform, R_entry: RotationMatrix, feasible_entries: list[RigidTransform], rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD
) -> list[RotationMatrix]:
    """The hand's orientations of the user side: the current one; half-way toward the refused
    entry's ``R_entry``; that of the nearest (pose metric) of ``feasible_entries``, the task side's
    entries whose chain passed (the nearest only: each orientation adds a hundred candidates, and
    the nearest is the smallest turn). One within :data:`DISTINCT_ROTATION_RAD` of an orientation
    already taken is left out."""
    rotations = [X_cur.rotation()]
    wanted = [_rotation_toward(X_cur.rotation(), R_entry, 0.5)]
    if feasible_entries:
        wanted.append(min(feasible_entries, key=lambda X: pose_distance(X_cur, X, rotation_weight=rotation_weight)).rotation())
    for R in wanted:
        if all(rotation_angle(R, kept) > DISTINCT_ROTATION_RAD for kept in rotations):
            rotations.append(R)
    return rotations


def user_side_candidates(X_cur: RigidTransform, rotations: list[RotationMatrix], radius_m: float) -> list[tuple[RigidTransform, str]]:
    """``X_cur`` turned to each of ``rotations`` (:func:`user_side_rotations`; the first is the
    current orientation) and moved along :data:`USER_DIRECTIONS` by :data:`USER_SHELLS_M` (within
    the radius) with each of them."""
    p_cur = X_cur.translation()
    found = [(RigidTransform(R, p_cur), "user") for R in rotations[1:]]
    for shell in USER_SHELLS_M:
        if shell > radius_m:
            break
        for direction in USER_DIRECTIONS:
            for R in rotations:
                found.append((RigidTransform(R, p_cur + shell * direction), "user"))
    return found


def stratified_samples(tsr, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``count`` coordinate vectors ``b`` of ``tsr`` by Latin hypercube sampling: each free row's
    range cut into ``count`` equal strata, one sample in each, the rows' strata paired by a random
    permutation per row. An angle row that spans a full turn or more is stratified over one turn
    from its lower bound (a pose repeats every turn). Same ``rng`` state, same samples."""
    lower, upper = tsr.bounds[:, 0], tsr.bounds[:, 1].copy()
    for row in range(3, 6):
        upper[row] = min(upper[row], lower[row] + 2.0 * np.pi)
    strata = np.array([rng.permutation(count) for _ in range(len(lower))]).T  # (count, 6)
    u = (strata + rng.uniform(size=strata.shape)) / count
    return [lower + fraction * (upper - lower) for fraction in u]


def _entry_configuration(connector: Connector, X_entry: RigidTransform, q_arm: np.ndarray, task: Task) -> np.ndarray | None:
    """An arm configuration at ``X_entry`` by local IK from ``q_arm`` (collision-free), or None."""
    q = np.array(q_arm, dtype=float)
    tolerances = task.tolerances
    for _ in range(ENTRY_IK_CALLS):
        q, position_error, rotation_error, _, _ = connector.solve_local_ik(X_entry, q, tolerances)
        if tolerances.converged(position_error, rotation_error):
            break
    else:
        if not tolerances.at_goal(position_error, rotation_error):
            return None
    return q if connector.check_configuration(q) is None else None


def _clear_part(connector: Connector, X_from: RigidTransform, X_to: RigidTransform, q_from: np.ndarray, allowed) -> tuple[list, np.ndarray | None]:
    """The poses of the connect from ``X_from`` toward ``X_to`` that are clear of where it failed
    (less :data:`BACKWARD_BACKOFF` waypoints; every :data:`BACKWARD_STRIDE`-th and the last), and
    the arm configuration at the last of them (None if none)."""
    back = connector.connect(X_from, X_to, q_from, allowed=allowed)
    path = back.ee_path
    clear = len(path) if back.success else max((back.failed_waypoint or 0) - BACKWARD_BACKOFF, 0)
    if clear == 0:
        return [], None
    return [path[index] for index in sorted(set(range(0, clear, BACKWARD_STRIDE)) | {clear - 1})], back.q_path[clear - 1]


def task_side_candidates(
    connector: Connector,
    task: Task,
    X_cur: RigidTransform,
    q_arm: np.ndarray,
    b_list: list[np.ndarray],
    radius_m: float,
    rotation_weight: float,
    deadline: float,
) -> tuple[list[tuple[RigidTransform, str]], list]:
    """Poses on backward connects from entry poses whose chain (through the grasp) passes, toward
    ``X_cur``, within the radius (docs/design-notes.md), and the entry poses whose chains passed."""
    found = []
    passed = []

    def within(path):
        return [X for X in path if pose_distance(X_cur, X, rotation_weight=rotation_weight) <= radius_m]

    for b in b_list:
        if time.perf_counter() > deadline:
            break
        poses = task.tsr.poses(b)
        q_entry = _entry_configuration(connector, poses[0], q_arm, task)
        if q_entry is None:
            continue
        connector.set_posture(q_entry)
        ok, *_ = connect_chain(connector, task, b, q_entry)  # A2's connects: the grasp configurations
        if not ok:
            continue
        passed.append(poses[0])
        allowed = allowed_contacts(connector, task, 0)
        near = within(_clear_part(connector, poses[0], X_cur, q_entry, allowed)[0])
        if not near and len(poses) > 1:
            # Blocked before the radius: back out the way the hand goes in (away from the next via
            # point, as far as that one is) first, then toward X_cur from there.
            X_out = RigidTransform(poses[0].rotation(), 2.0 * poses[0].translation() - poses[1].translation())
            out, q_out = _clear_part(connector, poses[0], X_out, q_entry, allowed)
            near = within(out + (_clear_part(connector, out[-1], X_cur, q_out, allowed)[0] if q_out is not None else []))
        found += [(X, "task") for X in within([poses[0]]) + near]
    return found, passed
